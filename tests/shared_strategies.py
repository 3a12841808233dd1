"""Hypothesis strategies that the tests of the compiled core at random states share.

States, plants and true parameters about the origin of the default box; each test module builds
the gains of its own controller (with :data:`finite`).
"""

from __future__ import annotations

from typing import Any

import ii_manip as im
from hypothesis import strategies as st

#: The keywords of ``st.floats`` for a finite number.
finite = {"allow_nan": False, "allow_infinity": False}

plant_st = st.builds(
    im.PlantParams,
    D=st.floats(0.5, 2.0),
    M=st.floats(0.02, 0.1),
    B=st.floats(0.5, 2.0),
    Km=st.floats(5.0, 15.0),
    H=st.floats(0.2, 1.0),
    N=st.floats(5.0, 15.0),
)

theta_st = st.tuples(st.floats(0.0, 0.5), st.floats(0.0, 0.5), st.floats(0.0, 0.5))


def seven_states(last: float) -> Any:
    """(x1, x2, x3, theta_hat1, theta_hat2, theta_hat3) about the origin, then the controller's
    seventh state (such as "ii_ext"'s x4 or a load estimate) in [-last, last]."""
    return st.tuples(
        st.floats(-1.2, 1.2),
        st.floats(-1.0, 1.0),
        st.floats(-1.0, 1.0),
        st.floats(-1.0, 1.0),
        st.floats(-1.0, 1.0),
        st.floats(0.0, 1.0),
        st.floats(-last, last),
    )
