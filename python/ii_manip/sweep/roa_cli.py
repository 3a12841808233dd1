"""The ``roa`` command for the ``ii-manip`` registry (defined in :mod:`ii_manip.sweep.cli`)."""

from .cli import add_roa_parser as add_parser
from .cli import run_roa as run

__all__ = ["add_parser", "run"]
