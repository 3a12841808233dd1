"""``python -m ii_manip``: the same command line as the ``ii-manip`` console script."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
