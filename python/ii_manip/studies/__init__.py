"""The studies behind ``ii-manip reproduce``, as siblings: :mod:`.paper` (the paper's
simulation study and its claims) and :mod:`.robustness` (its stability claim under stress
conditions), each with what it runs, its verdicts and its report; :mod:`.verdicts` holds the
rules both judge by, and :mod:`.reproduce` runs both and writes the files."""
