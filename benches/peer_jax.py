"""The JAX + diffrax peer: ``jax.vmap`` of ``diffrax.diffeqsolve`` with Dopri5 and a
PIDController at the workload tolerances, compiled once with ``jax.jit``.

diffrax's defaults already match the workload's step control: RMS error norm with
sc_i = atol + rtol * max(|y0_i|, |y1_i|), safety 0.9, factors in [0.2, 10], an integral-only
controller (pcoeff = 0, icoeff = 1) and Hairer's initial step guess (dt0=None). Stopping on
divergence, a non-finite state or a singular input gain is a boolean event, checked at the end
of each accepted step, as ii_manip does.

Counting RHS evaluations inside a compiled solve would slow it down, so ``n_rhs`` is computed
from diffrax's step statistics as ``6 * steps_attempted + RHS_PER_SOLVE``: Dopri5 has seven
stages with the last reused as the next step's first, and the constant (evaluations outside the
step loop) is measured by :func:`count_rhs_once`.

Under ``vmap`` the batched while loop runs until the slowest trajectory is done, with finished
lanes masked, so the work actually done per trajectory is the batch's largest step count, not
its own; ``n_rhs`` reports the trajectory's own count.

Importing this module raises ImportError when jax or diffrax is missing; the runner catches it.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from workload import (  # noqa: E402
    ATOL,
    B0,
    D0,
    DELTA,
    DIVERGE_ABOVE,
    H0,
    K1,
    K2,
    KM0,
    M0,
    MAX_STEPS,
    N0,
    RTOL,
    SINGULAR_EPS,
    T_FINAL,
    PeerResult,
    Status,
    Workload,
)

# Evaluations outside the step loop, as counted by count_rhs_once with diffrax 0.7 (the test
# suite re-checks it, so a diffrax release that changes it is noticed).
RHS_PER_SOLVE = 1
RHS_PER_STEP = 6


def vector_field(_t: jax.Array, y: jax.Array, theta: jax.Array) -> jax.Array:
    """The "ii" closed-loop right-hand side of one trajectory (state (6,), theta (3,))."""
    x1, x2, x3, a1, a2, a3 = y[0], y[1], y[2], y[3], y[4], y[5]
    s1 = jnp.sin(0.1 * x1)
    s0 = jnp.sin(x1)
    x1s = x1 * x1
    x2s = x2 * x2
    x3s = x3 * x3
    e1 = a1 + K1 * x1s * x1  # th1_hat + beta1
    e2 = a2 + K2 * x2s * x2  # th2_hat + beta2
    f1 = x2 + x1s * e1 + 0.2 * s1
    f2 = D0 * x3 + x2s * e2 - B0 * x2 - N0 * s0
    zeta = x3 + x2s * e2 / D0
    num = -DELTA * zeta + KM0 * x2 + H0 * x3 - (2.0 / D0) * x2 * e2 * f2
    u = num / (M0 * (1.0 + a3 * x3s))
    return jnp.stack(
        [
            x2 + theta[0] * x1s + 0.2 * s1,
            D0 * x3 + theta[1] * x2s - B0 * x2 - N0 * s0,
            M0 * (1.0 + theta[2] * x3s) * u - KM0 * x2 - H0 * x3,
            -3.0 * K1 * x1s * f1,
            -3.0 * K2 * x2s * f2,
            jnp.zeros_like(x1),
        ]
    )


def _must_stop(_t, y, _args, **_kwargs):
    # NaN fails "<=", so this also stops on a non-finite state.
    bounded = jnp.all(jnp.abs(y) <= DIVERGE_ABOVE)
    return jnp.logical_not(bounded) | (1.0 + y[5] * y[2] * y[2] <= SINGULAR_EPS)


def _solve_one(theta, y0, t_final, rtol, atol, field=vector_field):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Dopri5(),
        0.0,
        t_final,
        None,
        y0,
        args=theta,
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(_must_stop),
        max_steps=MAX_STEPS,
        throw=False,
    )
    return (
        sol.ys[-1],
        sol.ts[-1],
        sol.result._value,
        sol.stats["num_accepted_steps"],
        sol.stats["num_steps"],
    )


_batched = jax.jit(jax.vmap(_solve_one, in_axes=(0, 0, None, None, None)))
_compiled: dict = {}


def compile_for(n: int) -> None:
    """Compile the batched solver ahead of time for ``n`` trajectories (XLA compiles per shape),
    so that timed calls of that size do not include compilation."""
    theta = jax.ShapeDtypeStruct((n, 3), jnp.float64)
    y0 = jax.ShapeDtypeStruct((n, 6), jnp.float64)
    scalar = jax.ShapeDtypeStruct((), jnp.float64)
    _compiled[n] = _batched.lower(theta, y0, scalar, scalar, scalar).compile()


def _status(result_code: np.ndarray, y: np.ndarray) -> np.ndarray:
    """ii_manip status codes from diffrax result codes and final states."""
    ok = int(diffrax.RESULTS.successful._value)
    event = int(diffrax.RESULTS.event_occurred._value)
    max_steps = int(diffrax.RESULTS.max_steps_reached._value)
    st = np.full(result_code.shape, Status.STEP_TOO_SMALL, dtype=np.int8)
    st[result_code == ok] = Status.OK
    st[result_code == max_steps] = Status.MAX_STEPS
    ev = result_code == event
    # Same precedence as ii_manip: divergence over a singular gain over a non-finite state.
    st[ev & ~np.all(np.isfinite(y), axis=1)] = Status.NONFINITE
    st[ev & (1.0 + y[:, 5] * y[:, 2] ** 2 <= SINGULAR_EPS)] = Status.SINGULAR_INPUT
    st[ev & np.any(np.abs(y) > DIVERGE_ABOVE, axis=1)] = Status.DIVERGED
    return st


def dopri5(
    workload: Workload, *, rtol: float = RTOL, atol: float = ATOL, t_final: float = T_FINAL
) -> PeerResult:
    """Solve every trajectory of ``workload`` in one vmapped, jitted diffrax call.

    Returns
    -------
    PeerResult
        ``n_rhs`` = 6 * attempted steps + ``RHS_PER_SOLVE`` (see the module docstring).
    """
    solver = _compiled.get(len(workload), _batched)
    ys, ts, codes, n_acc, n_all = jax.block_until_ready(
        solver(workload.theta, workload.y0, np.float64(t_final), np.float64(rtol), np.float64(atol))
    )
    y = np.asarray(ys)
    n_all = np.asarray(n_all, dtype=np.int64)
    return PeerResult(
        _status(np.asarray(codes), y),
        np.asarray(ts),
        y,
        np.asarray(n_acc, dtype=np.int64),
        RHS_PER_STEP * n_all + RHS_PER_SOLVE,
    )


def count_rhs_once(theta: np.ndarray, y0: np.ndarray, t_final: float = 1.0) -> tuple[int, int]:
    """Count the vector-field calls of one (unbatched) solve with a host callback.

    Returns
    -------
    (counted, estimated) : tuple of int
        The evaluations actually made and ``6 * steps + RHS_PER_SOLVE``; they should be equal.
    """
    calls = [0]

    def bump(_):
        calls[0] += 1

    def counted_field(t, y, args):
        jax.debug.callback(bump, t, ordered=True)
        return vector_field(t, y, args)

    _y, _t, _code, _acc, n_all = jax.jit(
        lambda th, y: _solve_one(th, y, t_final, RTOL, ATOL, field=counted_field)
    )(jnp.asarray(theta), jnp.asarray(y0))
    jax.effects_barrier()
    return calls[0], RHS_PER_STEP * int(n_all) + RHS_PER_SOLVE
