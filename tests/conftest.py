"""Shared test configuration: Hypothesis profiles.

``ci`` is deterministic (derandomized) and has no per-example deadline, so a slow shared machine
cannot turn a correct property into a flaky failure. It is selected whenever ``CI`` is set.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI") else "dev")
