"""Shared test configuration: Hypothesis profiles.

``ci`` is deterministic (derandomized) and has no per-example deadline, so a slow shared machine
cannot turn a correct property into a flaky failure. It is selected whenever ``CI`` is set.

``random`` explores afresh on every run (give ``--hypothesis-seed`` to replay one run) and
prints the blob of a failing example; ``.ci/run`` runs the Hypothesis tests once more under it
with a new seed, so that what random exploration finds, CI finds too. Select it, or any
profile, with ``II_MANIP_HYPOTHESIS=NAME``.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("random", derandomize=False, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile(
    os.environ.get("II_MANIP_HYPOTHESIS") or ("ci" if os.environ.get("CI") else "dev")
)
