"""The stiff "ii_ext" rows of the default box and their independent SciPy reference, for the
tests of the stiff methods ("rodas5p", "auto").

At gamma3 = 0.7, kappa = 0.5, c4 = 2 the "ii_ext" loop is stiff for a short transient
(closed-loop eigenvalues down to -2e5...-2e8), where Dormand-Prince runs out of steps on a
quarter of the default box. The reference integrates the specification's right-hand side
(``reference_models``, which never calls the core) with SciPy's LSODA at rtol 1e-9: an
implicit multistep method, independent of the core's Rosenbrock method and its Jacobians.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_models as rm
from scipy.integrate import solve_ivp

im = pytest.importorskip("ii_manip")
from ii_manip.sweep.runner import DEFAULT_THETA, DEFAULT_X0  # noqa: E402
from ii_manip.sweep.sampling import sample_inputs  # noqa: E402

STIFF = im.IIExtGains(gamma3=0.7, kappa=0.5, c4=2.0)
T_FINAL = 20.0


def box_rows(n: int):
    """The default sweep box with theta_hat(0) = 0, as ``ii_manip.sweep`` samples it."""
    return sample_inputs(0, np.arange(n), DEFAULT_THETA, DEFAULT_X0, "zero")


def reference(theta, x0, th0) -> tuple[str, np.ndarray]:
    """The outcome ("ok" or "diverged") and the final state of LSODA at rtol 1e-9."""
    u0 = rm.ii_ext_initial_input(x0, th0, None, STIFF)
    y0 = np.concatenate([x0, th0, [u0]])

    def fun(t, s):
        return rm.rhs_ii_ext(t, s, theta, None, STIFF)

    def diverged(t, s):
        return float(np.max(np.abs(s))) - 1e4

    diverged.terminal = True
    sol = solve_ivp(
        fun, (0.0, T_FINAL), y0, method="LSODA", rtol=1e-9, atol=1e-12, events=[diverged]
    )
    assert sol.status in (0, 1), sol.message
    return ("diverged" if sol.status == 1 else "ok"), sol.y[:, -1]


def assert_row_agrees_with_reference(out, i: int, theta, x0, th0) -> None:
    """Row `i` of the batch `out` (of the rows `theta`, `x0`, `th0` under ``STIFF`` up to
    ``T_FINAL``) ends as the reference does, and where it ends OK, at its final state to 1e-5
    relative to max(|y|, 1)."""
    outcome, y_ref = reference(theta[i], x0[i], th0[i])
    status = im.Status(int(out.status[i]))
    assert status == (im.Status.OK if outcome == "ok" else im.Status.DIVERGED), (i, status)
    if outcome == "ok":
        scale = np.maximum(np.abs(y_ref), 1.0)
        err = np.max(np.abs(out.state_final[i] - y_ref) / scale)
        assert err <= 1e-5, (i, err, out.state_final[i], y_ref)
