"""The controller registry (``ii_manip.controllers``) against the compiled core's table, and
the modules that read it."""

from __future__ import annotations

import dataclasses

import ii_manip as im
import numpy as np
import pytest
from ii_manip import _ii_core, controllers
from ii_manip.controllers import REGISTRY, flat_gain_names
from ii_manip.plotting.trajectories import Series
from ii_manip.studies.paper import CONTROLLER_LABELS, default_gains, parameter_estimates
from ii_manip.sweep.config import batch_kwargs, build_config

STATE = np.array([0.3, -0.2, 0.1, 0.05, 0.1, 0.2])
THETA = np.array([0.1, 0.2, 0.3])


def _distinct_gains(gains_class: type) -> tuple[object, tuple[float, ...]]:
    """An instance whose values all differ from their defaults (numbers also from each other),
    and those values in flattened field order as the core takes them (a flag as 1.0 or 0.0)."""
    kwargs, flat = {}, []
    value = 1.25
    for field in dataclasses.fields(gains_class):
        if isinstance(field.default, bool):
            # a flag (IIExtGains.anti_windup): the core takes it as 1.0 or 0.0
            kwargs[field.name] = not field.default
            flat.append(float(kwargs[field.name]))
            continue
        if isinstance(field.default, tuple):
            kwargs[field.name] = tuple(value + i for i in range(len(field.default)))
        else:
            kwargs[field.name] = value
        items = kwargs[field.name]
        flat.extend(items if isinstance(items, tuple) else (items,))
        value += 10.0
    return gains_class(**kwargs), tuple(flat)


# ------------------------------------------------------------------------------- the registry


def test_the_public_lists_are_the_cores():
    assert isinstance(_ii_core.CONTROLLERS, tuple) and isinstance(_ii_core.METHODS, tuple)
    assert im.CONTROLLERS is _ii_core.CONTROLLERS
    assert im.METHODS is _ii_core.METHODS
    assert tuple(REGISTRY) == im.CONTROLLERS
    assert set(_ii_core.CONTROLLER_GAINS) == set(im.CONTROLLERS)
    assert set(_ii_core.CONTROLLER_STATE_DIM) == set(im.CONTROLLERS)
    assert len(set(im.CONTROLLERS)) == len(im.CONTROLLERS)


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_gains_class_fields_are_in_the_cores_order(controller):
    entry = REGISTRY[controller]
    assert entry.name == controller
    assert flat_gain_names(entry.gains) == _ii_core.CONTROLLER_GAINS[controller]
    assert entry.gain_names == _ii_core.CONTROLLER_GAINS[controller]
    # as_tuple() (what the core receives) follows the same order.
    gains, flat = _distinct_gains(entry.gains)
    assert gains.as_tuple() == flat


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_gains_class_defaults_are_the_cores(controller):
    # gains=None makes the core use its own defaults; the class's must give the same law.
    default = REGISTRY[controller].gains()
    # The controller's own states, if any, after the six.
    state = np.r_[STATE, 2.5][: REGISTRY[controller].state_dim]
    for fn, args in (
        (im.control, (state,)),
        (im.closed_loop_rhs, (state, THETA)),
        (im.lyapunov, (state, THETA)),
    ):
        ours = fn(*args, controller=controller, gains=default)
        core = fn(*args, controller=controller, gains=None)
        np.testing.assert_array_equal(ours, core, err_msg=f"{fn.__name__}")


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_gains_of_another_class_are_refused(controller):
    others = {e.gains for e in REGISTRY.values()} - {REGISTRY[controller].gains}
    assert others, "every controller takes the same gains class"
    state = np.r_[STATE, 2.5][: REGISTRY[controller].state_dim]
    for other in others:
        with pytest.raises(TypeError, match=r"^gains: controller .* takes "):
            im.control(state, controller=controller, gains=other())


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_state_dim_is_the_length_of_the_closed_loop_state(controller):
    dim = _ii_core.CONTROLLER_STATE_DIM[controller]
    assert REGISTRY[controller].state_dim == dim
    state = np.r_[STATE, 2.5][:dim]
    assert im.closed_loop_rhs(state, THETA, controller=controller).shape == (dim,)
    res = im.batch_sim(THETA, STATE[:3], controller=controller, t_final=0.1, t_eval=[0.0, 0.1])
    assert res.state_final.shape == (1, dim) and res.states.shape == (1, 2, dim)


def test_a_registry_out_of_step_with_the_core_is_refused_at_import():
    entries = controllers._ENTRIES
    with pytest.raises(ImportError, match=rf"missing here: \['{entries[-1].name}'\]"):
        controllers._registry(entries[:-1])
    extra = dataclasses.replace(entries[0], name="pid")
    with pytest.raises(ImportError, match=r"unknown to the core: \['pid'\]"):
        controllers._registry((*entries, extra))
    with pytest.raises(ImportError, match="rebuild the extension"):
        controllers._registry(entries[::-1])


# ------------------------------------------------------------------------------ the sweep side


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_sweep_configuration_rebuilds_each_controllers_gains(controller):
    gains, _ = _distinct_gains(REGISTRY[controller].gains)
    common = dict(theta=THETA, x0=STATE[:3], theta_hat0="zero", seed=1, chunk_size=None)
    config = build_config(4, controllers=[controller], gains={controller: gains}, **common)
    assert batch_kwargs(config, controller)["gains"] == gains
    # One gains object applies to the controllers of its class and to no other.
    config = build_config(4, controllers=list(im.CONTROLLERS), gains=gains, **common)
    for c in im.CONTROLLERS:
        got = batch_kwargs(config, c)["gains"]
        assert got == (gains if REGISTRY[c].gains is type(gains) else None), c


def test_sweep_refuses_a_gains_object_of_no_controller():
    with pytest.raises(TypeError, match=r"^gains must be IIGains, BSGains, IIExtGains, a dict"):
        im.sweep(2, gains=im.PlantParams(), progress=False)


def test_cli_method_choices_are_the_list():
    from ii_manip.cli import build_parser

    parser = build_parser()
    for command in (["sweep", "--n", "2"], ["roa"]):
        for method in im.METHODS:
            assert parser.parse_args([*command, "--method", method]).method == method
        with pytest.raises(SystemExit):
            parser.parse_args([*command, "--method", "euler"])


# ------------------------------------------------------------------- reports and figures


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_reports_use_each_controllers_gains_class(controller):
    assert type(default_gains(controller)) is REGISTRY[controller].gains
    state = np.r_[STATE, 2.5][: REGISTRY[controller].state_dim]
    estimate = parameter_estimates(state, controller)
    g = default_gains(controller)
    if isinstance(g, im.IIGains):
        # I&I: theta_hat + beta(x), beta = (k1 x1^3, k2 x2^3, 0).
        beta = [g.k1 * STATE[0] ** 3, g.k2 * STATE[1] ** 3, 0.0]
        np.testing.assert_allclose(estimate - STATE[3:], beta, rtol=1e-12)
    elif isinstance(g, im.IIExtGains):
        # beta3 = gamma3 M0 x3^3 x4 / 3 with x4 = u the seventh state.
        m0 = im.PlantParams().M0
        beta = [g.k1 * STATE[0] ** 3, g.k2 * STATE[1] ** 3, g.gamma3 * m0 * STATE[2] ** 3 * 2.5 / 3]
        np.testing.assert_allclose(estimate - STATE[3:], beta, rtol=1e-12)
    else:
        np.testing.assert_array_equal(estimate, STATE[3:])


def test_labels_and_styles_tell_the_controllers_apart():
    labels = [e.label for e in REGISTRY.values()]
    styles = [(e.style["color"], e.style["linestyle"]) for e in REGISTRY.values()]
    assert len(set(labels)) == len(labels) and len(set(styles)) == len(styles)
    empty = np.empty((0,))
    for c, entry in REGISTRY.items():
        assert c in entry.label and CONTROLLER_LABELS[c] == entry.label
        series = Series(c, entry.label, empty, empty, empty, empty)
        assert series.style == dict(entry.style)
    assert Series("nope", "x", empty, empty, empty, empty).style == {"linewidth": 1.9}


def test_reports_refuse_a_controller_they_cannot_estimate_for():
    # No fallback to theta_hat: a name that is no controller of the core is an error.
    with pytest.raises(ValueError, match=r"^controller: "):
        parameter_estimates(STATE, "nope")


# ---------------------------------------------------------------- the core's estimate of theta


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_estimate_is_what_est_error_measures(controller):
    theta = np.array([0.1, 0.2, 0.3])
    res = im.batch_sim(theta, [0.5, 0.0, 0.0], [0.0, 0.0, 0.3], controller=controller, t_final=1.0)
    est = im.estimate(res.state_final, controller=controller)
    assert est.shape == (1, 3)
    np.testing.assert_allclose(np.linalg.norm(est[0] - theta), res.est_error[0], rtol=1e-12)


@pytest.mark.parametrize("controller", im.CONTROLLERS)
def test_estimate_keeps_the_leading_axes(controller):
    dim = REGISTRY[controller].state_dim
    rng = np.random.default_rng(7)
    states = rng.uniform(-1.0, 1.0, size=(2, 3, dim))
    est = im.estimate(states, controller=controller)
    assert est.shape == (2, 3, 3)
    for i in range(2):
        for j in range(3):
            np.testing.assert_array_equal(
                est[i, j], im.estimate(states[i, j], controller=controller)
            )
    # theta_hat plus beta(x): backstepping's estimate is theta_hat itself.
    if controller == "bs":
        np.testing.assert_array_equal(est, states[..., 3:6])


def test_estimate_takes_the_gains_and_the_plant():
    state = np.array([0.5, -0.4, 0.3, 0.1, 0.2, 0.3, 1.5])
    base = im.estimate(state, controller="ii_ext")
    gains = im.IIExtGains(k1=2.0)
    assert im.estimate(state, controller="ii_ext", gains=gains)[0] != base[0]
    lighter = im.PlantParams(M=0.1)
    assert im.estimate(state, controller="ii_ext", plant=lighter)[2] != base[2]


@pytest.mark.parametrize(
    ("state", "controller", "match"),
    [
        ([0.0] * 6, "nope", r"^controller: "),
        ([0.0] * 6, "ii_ext", r"^state: .*7 values"),
        ([[0.0] * 7], "ii", r"^state: .*6 values"),
        ([0.0, np.nan, 0.0, 0.0, 0.0, 0.0], "ii", r"^states: states\[0, 1\] = NaN"),
        ([[0.0] * 6, [0.0, 0.0, np.inf, 0.0, 0.0, 0.0]], "bs", r"^states: states\[1, 2\] = inf"),
    ],
)
def test_estimate_refuses_bad_states_naming_them(state, controller, match):
    with pytest.raises(ValueError, match=match):
        im.estimate(state, controller=controller)
