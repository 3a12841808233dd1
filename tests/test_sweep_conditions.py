"""Sweeps and region maps under stress conditions: plant factors, input bound, disturbance.

The conditions are sampled like θ (sample i depends on (seed, i) only) from random streams of
their own, so that a sweep without them keeps its samples, table and configuration digest; a
sweep with them must equal ``batch_sim`` run directly with the per-row ``plant_true``,
``u_max`` and ``disturbance`` arrays, bit for bit, resume, and refuse a changed condition.
"""

from __future__ import annotations

import math

import ii_manip as im
import numpy as np
import pytest
from ii_manip.sweep import Fixed, Normal, SweepConfigError, SweepResult, Uniform, roa, sweep
from ii_manip.sweep.columns import COLUMNS, CONDITION_COLUMNS, OUTPUT_FIELDS, table_columns
from ii_manip.sweep.config import (
    PLANT_FIELDS,
    batch_kwargs,
    build_config,
    config_hash,
    decode_conditions,
)
from ii_manip.sweep.distributions import NORMAL_REACH, distribution_from_dict
from ii_manip.sweep.sampling import (
    CONDITION_STREAMS,
    philox4x32,
    sample_all,
    sample_conditions,
    sample_inputs,
)

THETA = Uniform((0.0, 0.0, 0.0), (0.4, 0.4, 0.4))
X0 = Uniform((-1.2, -0.5, 0.0), (1.2, 0.5, 0.0))
FACTORS = Uniform((0.8,) * 6, (1.2,) * 6)
U_MAX = Uniform([0.5], [3.0])
DISTURBANCE = Uniform((-0.3, -0.3, 0.5), (0.3, 0.3, 4.0))
CONDITIONS = {"plant_factor": FACTORS, "u_max": U_MAX, "disturbance": DISTURBANCE}
#: A nominal plant off the defaults, so that plant_true = plant * factors is checked against
#: the plant the sweep was given, not against PlantParams().
PLANT = im.PlantParams(D=1.1, M=0.06, B=0.9, Km=9.0, H=0.55, N=9.5)
BASE = dict(theta=THETA, x0=X0, seed=11, t_final=2.0, progress=False, plant=PLANT)
N = 30


def plant_row(plant: im.PlantParams) -> np.ndarray:
    return np.array([getattr(plant, name) for name in PLANT_FIELDS])


# ------------------------------------------------------------- configuration and sampling


def test_configurations_without_conditions_keep_their_digests():
    # Digests that ii_manip stamped on these two sweep configurations before sweeps had
    # conditions: directories written then must still resume.
    plain = build_config(
        48,
        controllers=("ii", "bs"),
        theta=THETA,
        x0=X0,
        theta_hat0="zero",
        seed=7,
        chunk_size=48,
        t_final=3.0,
    )
    assert config_hash(plain) == "eafbb9a5abfa3c9b"
    busy = build_config(
        30,
        controllers=("ii", "bs", "ii_ext"),
        theta=Normal((0.1, 0.1, 0.1), (0.02, 0.0, 0.05)),
        x0=Uniform((-1, 0, 0), (1, 0, 0)),
        theta_hat0=Uniform(0, 0.1),
        seed=2**40 + 3,
        chunk_size=7,
        t_final=3.0,
        method="rk4",
        plant=im.PlantParams(D=1.1),
        gains=im.IIGains(delta=2.0),
    )
    assert config_hash(busy) == "5b632f6164f94096"
    for config in (plain, busy):
        assert not set(config) & set(CONDITION_STREAMS)
        assert config["sampler"]["streams"] == {"theta": 0, "x0": 1, "theta_hat0": 2}
        assert decode_conditions(config) == {}
    with_u_max = build_config(
        48,
        controllers=("ii", "bs"),
        theta=THETA,
        x0=X0,
        theta_hat0="zero",
        seed=7,
        chunk_size=48,
        t_final=3.0,
        u_max=5.0,
    )
    assert config_hash(with_u_max) != config_hash(plain)
    assert with_u_max["u_max"] == 5.0
    assert {k: v for k, v in with_u_max.items() if k != "u_max"} == plain


def _reference_uniforms(seed: int, i: int, stream: int, blocks: int) -> list[float]:
    """The documented layout, written out: counter (i_lo, i_hi, stream, block), seed as key,
    (w0, w1) and (w2, w3) of each block combined into 53-bit doubles."""
    out = []
    for block in range(blocks):
        counter = [np.array([w], dtype=np.uint32) for w in (i % 2**32, i // 2**32, stream, block)]
        w = [int(x[0]) for x in philox4x32(counter, (seed % 2**32, seed // 2**32))]
        out += [
            ((w[0] >> 5) * 2**26 + (w[1] >> 6)) / 2**53,
            ((w[2] >> 5) * 2**26 + (w[3] >> 6)) / 2**53,
        ]
    return out


@pytest.mark.parametrize("seed", [0, 11, 2**64 - 1])
def test_conditions_follow_the_documented_counters(seed):
    idx = np.array([0, 1, 17, 2**32 + 3])
    th, x, th_hat, cond = sample_all(
        seed, idx, THETA, X0, Normal(0.1, 0.05), {**CONDITIONS, "u_max": Normal([2.0], [0.1])}
    )
    for r, i in enumerate(idx.tolist()):
        u = _reference_uniforms(seed, i, 0, 3)
        assert th[r].tolist() == [0.4 * u[0], 0.4 * u[2], 0.4 * u[4]]
        u = _reference_uniforms(seed, i, CONDITION_STREAMS["plant_factor"], 6)
        assert cond["plant_factor"][r].tolist() == [0.8 + (1.2 - 0.8) * v for v in u[0::2]]
        u = _reference_uniforms(seed, i, CONDITION_STREAMS["disturbance"], 3)
        want = [-0.3 + (0.3 - -0.3) * u[0], -0.3 + (0.3 - -0.3) * u[2], 0.5 + 3.5 * u[4]]
        assert cond["disturbance"][r].tolist() == want
        u = _reference_uniforms(seed, i, CONDITION_STREAMS["u_max"], 1)
        z = math.sqrt(-2.0 * math.log1p(-u[0])) * math.cos(2.0 * math.pi * u[1])
        assert cond["u_max"][r] == pytest.approx(2.0 + 0.1 * z, rel=1e-14)


def test_inputs_do_not_change_with_conditions():
    idx = np.arange(300)
    for theta_hat0 in ("zero", "theta3_known", Uniform(0.0, 0.2)):
        plain = sample_inputs(3, idx, THETA, X0, theta_hat0)
        *with_conditions, cond = sample_all(3, idx, THETA, X0, theta_hat0, CONDITIONS)
        for a, b in zip(plain, with_conditions):
            assert np.array_equal(a, b)
        assert set(cond) == set(CONDITIONS)


def test_conditions_depend_only_on_seed_and_index():
    idx = np.arange(500)
    whole = sample_conditions(5, idx, CONDITIONS)
    assert whole["plant_factor"].shape == (500, 6)
    assert whole["u_max"].shape == (500,) and whole["disturbance"].shape == (500, 3)
    pieces = [sample_conditions(5, idx[a:b], CONDITIONS) for a, b in [(0, 1), (1, 260), (260, 500)]]
    perm = np.random.default_rng(1).permutation(500)
    shuffled = sample_conditions(5, idx[perm], CONDITIONS)
    alone = {name: sample_conditions(5, idx, {name: law}) for name, law in CONDITIONS.items()}
    other_seed = sample_conditions(6, idx, CONDITIONS)
    for name, values in whole.items():
        assert np.array_equal(np.concatenate([p[name] for p in pieces]), values)
        assert np.array_equal(shuffled[name], values[perm])
        # a condition's draws do not depend on which other conditions the sweep has
        assert np.array_equal(alone[name][name], values)
        assert not np.array_equal(other_seed[name], values)
    # inside the boxes, and independent of each other and of theta (other streams)
    f = whole["plant_factor"]
    assert np.all((f >= 0.8) & (f < 1.2))
    assert np.all((whole["u_max"] >= 0.5) & (whole["u_max"] < 3.0))
    th = sample_inputs(5, idx, THETA, X0, "zero")[0]
    corr = np.corrcoef(np.column_stack([f, th, whole["disturbance"]]).T)
    assert np.max(np.abs(corr - np.eye(len(corr)))) < 0.2
    # a constant bound, inf included
    assert np.array_equal(
        sample_conditions(5, idx[:3], {"u_max": math.inf})["u_max"], [math.inf] * 3
    )


def test_distributions_of_one_three_and_six_components():
    assert FACTORS.size == 6 and U_MAX.size == 1 and Uniform(0.0, 1.0).size == 3
    assert Uniform(0.9, (1.1,) * 6) == Uniform((0.9,) * 6, (1.1,) * 6)
    assert Normal([1.0], 0.1).size == 1 and Fixed((1.0,) * 6).size == 6
    for law in (FACTORS, U_MAX, Normal((1.0,) * 6, (0.1,) * 6), Fixed((1, 2, 3, 4, 5, 6))):
        assert distribution_from_dict(law.to_dict()) == law
    for make in (
        lambda: Uniform((0, 0), (1, 1)),
        lambda: Uniform((0,) * 4, (1,) * 4),
        lambda: Uniform((0, 0, 0), (1,) * 6),
        lambda: Normal((1.0,) * 6, -0.1),
        lambda: Fixed([]),
    ):
        with pytest.raises(ValueError):
            make()


def test_normal_bounds_contain_every_draw_and_are_tight():
    law = Normal((1.0, -2.0, 0.0), (0.1, 2.0, 0.0))
    low, high = law.bounds()
    # the extreme uniforms: the largest radius, at cos = 1 and cos = -1
    u_top = 1.0 - 2.0**-53
    extreme = law.transform(np.array([[u_top, 0.0] * 3, [u_top, 0.5] * 3]))
    assert np.all(extreme[0] <= high) and np.all(extreme[1] >= low)
    assert np.allclose(extreme[0], high, rtol=1e-8) and np.allclose(extreme[1], low, rtol=1e-8)
    z = law.transform(np.random.default_rng(0).random((10_000, 6)))
    assert np.all((z >= low) & (z <= high))
    assert NORMAL_REACH == pytest.approx(8.5717, abs=1e-4)


BAD = [
    ({"plant_factor": Uniform(0.9, 1.1)}, ValueError, "plant_factor: expected a Distribution of 6"),
    ({"plant_factor": (1.0, 1.0, 1.0)}, ValueError, "plant_factor: expected"),
    ({"plant_factor": "tight"}, ValueError, "plant_factor"),
    ({"plant_factor": Uniform((0.0,) + (0.9,) * 5, (1.1,) * 6)}, ValueError, "factor of D"),
    ({"plant_factor": (1.0, -0.5, 1.0, 1.0, 1.0, 1.0)}, ValueError, "factor of M"),
    # 1 - 8.57 * 0.2 < 0: a normal factor can reach a non-positive M
    ({"plant_factor": Normal((1.0,) * 6, (0.0, 0.2, 0.0, 0.0, 0.0, 0.0))}, ValueError, "of M"),
    ({"plant_factor": (1.0, 1.0, 1.0, float("nan"), 1.0, 1.0)}, ValueError, "finite"),
    ({"u_max": 0.0}, ValueError, "u_max must be positive"),
    ({"u_max": -2}, ValueError, "u_max must be positive"),
    ({"u_max": float("nan")}, ValueError, "u_max must be positive"),
    ({"u_max": True}, TypeError, "u_max must be"),
    ({"u_max": "5"}, TypeError, "u_max must be"),
    ({"u_max": [5.0]}, TypeError, "u_max must be"),
    ({"u_max": Uniform(1.0, 2.0)}, ValueError, "u_max: expected a Distribution of 1"),
    ({"u_max": Uniform([0.0], [2.0])}, ValueError, "u_max: the distribution can give 0.0"),
    ({"u_max": Normal([3.0], [1.0])}, ValueError, "u_max: the distribution can give -"),
    ({"disturbance": (0.1, 0.2)}, ValueError, "disturbance: expected"),
    ({"disturbance": (0.1, float("inf"), 1.0)}, ValueError, "disturbance"),
    ({"disturbance": Uniform((0.0,) * 6, (1.0,) * 6)}, ValueError, "disturbance: expected a Dis"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), BAD)
def test_bad_conditions_are_refused_naming_the_argument(kwargs, error, match):
    with pytest.raises(error, match=match):
        sweep(4, **BASE, **kwargs)


def test_good_conditions_in_the_configuration():
    config = build_config(
        4,
        controllers=("ii",),
        theta=THETA,
        x0=X0,
        theta_hat0="zero",
        seed=1,
        chunk_size=None,
        plant_factor=(1.0, 1.1, 0.9, 1.0, 1.0, 1.0),
        u_max=np.float32(math.inf),
        disturbance=[0.1, 0.0, 2.0],
    )
    assert config["plant_factor"] == Fixed((1.0, 1.1, 0.9, 1.0, 1.0, 1.0)).to_dict()
    assert config["u_max"] == math.inf and config["disturbance"]["value"] == [0.1, 0.0, 2.0]
    assert config["sampler"]["streams"] == {
        "theta": 0,
        "x0": 1,
        "theta_hat0": 2,
        "plant_factor": 3,
        "disturbance": 5,
    }
    # normal factors whose reach stays positive are accepted
    build_config(
        4,
        controllers=("ii",),
        theta=THETA,
        x0=X0,
        theta_hat0="zero",
        seed=1,
        chunk_size=None,
        plant_factor=Normal((1.0,) * 6, (0.1,) * 6),
        u_max=Normal([5.0], [0.5]),
    )
    assert table_columns({}) == COLUMNS
    cols = table_columns(config)
    at = cols.index("theta_hat3_0")
    assert cols[at + 1 : at + 11] == (
        "factor_D",
        "factor_M",
        "factor_B",
        "factor_Km",
        "factor_H",
        "factor_N",
        "u_max",
        "d0",
        "d1",
        "omega",
    )
    assert cols[at + 11] == "status"


def test_batch_kwargs_needs_the_rows_of_a_sweep_with_conditions():
    config = build_config(
        6,
        controllers=("ii",),
        theta=THETA,
        x0=X0,
        theta_hat0="zero",
        seed=2,
        chunk_size=None,
        plant=PLANT,
        **CONDITIONS,
    )
    with pytest.raises(ValueError, match="indices"):
        batch_kwargs(config, "ii")
    kw = batch_kwargs(config, "ii", np.arange(2, 5))
    cond = sample_conditions(2, np.arange(2, 5), CONDITIONS)
    assert np.array_equal(kw["plant_true"], plant_row(PLANT) * cond["plant_factor"])
    assert np.array_equal(kw["u_max"], cond["u_max"])
    assert np.array_equal(kw["disturbance"], cond["disturbance"])
    assert kw["plant"] == PLANT


# ------------------------------------------------------------------------ command line


def _parse(argv):
    from ii_manip.cli import build_parser

    return build_parser().parse_args(argv)


def test_cli_sweep_flags_reach_the_sweep(monkeypatch):
    from ii_manip.cli import sweep as cli_sweep

    seen = {}

    def fake_sweep(n, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt  # stop before anything runs; the CLI returns 130

    monkeypatch.setattr(cli_sweep, "sweep", fake_sweep)
    argv = ["sweep", "--n", "4", "--plant-tolerance", "10", "--u-max", "inf"]
    argv += ["--disturbance", "-0.1", "0.2", "3", "--no-progress"]
    args = _parse(argv)
    assert cli_sweep.run(args) == 130
    assert seen["plant_factor"] == Uniform((0.9,) * 6, (1.1,) * 6)
    assert seen["u_max"] == math.inf and seen["disturbance"] == [-0.1, 0.2, 3.0]
    seen.clear()
    assert cli_sweep.run(_parse(["sweep", "--n", "4", "--no-progress"])) == 130
    assert not {"plant_factor", "u_max", "disturbance"} & set(seen)
    roa_args = _parse(["roa", "--plant-factor", "1", "1.1", "0.9", "1", "1", "1.2", "--u-max", "4"])
    assert roa_args.plant_factor == [1.0, 1.1, 0.9, 1.0, 1.0, 1.2] and roa_args.u_max == 4.0
    assert roa_args.disturbance is None


@pytest.mark.parametrize(
    "argv",
    [
        ["sweep", "--n", "4", "--u-max", "0"],
        ["sweep", "--n", "4", "--u-max", "nan"],
        ["sweep", "--n", "4", "--u-max", "-1"],
        ["sweep", "--n", "4", "--plant-tolerance", "100"],
        ["sweep", "--n", "4", "--plant-tolerance", "-5"],
        ["sweep", "--n", "4", "--disturbance", "0", "1"],
        ["sweep", "--n", "4", "--disturbance", "0", "1", "inf"],
        ["roa", "--plant-factor", "1", "1", "1"],
        ["roa", "--u-max", "0"],
    ],
)
def test_cli_refuses_bad_condition_flags(argv, capsys):
    from ii_manip.cli import main

    assert main(argv) == 2
    flag = next(a for a in argv if a.startswith("--") and a != "--n")
    assert flag in capsys.readouterr().err


def test_cli_roa_refuses_a_nonpositive_factor(capsys):
    from ii_manip.cli import main

    argv = ["roa", "--grid", "2", "--plant-factor", "0", "1", "1", "1", "1", "1", "--no-progress"]
    assert main(argv) == 1
    assert "plant_factor" in capsys.readouterr().err


# ----------------------------------------------------------------- sweeps with the core


@pytest.fixture(scope="module")
def stressed() -> SweepResult:
    return sweep(N, chunk_size=N, controllers=("ii", "bs"), **BASE, **CONDITIONS)


def direct(res: SweepResult, controller: str, **extra) -> im.BatchResult:
    opts = {"t_final": BASE["t_final"], "plant": PLANT, **extra}
    return im.batch_sim(res.theta, res.x0, res.theta_hat0, controller=controller, **opts)


def assert_rows(res: SweepResult, controller: str, batch: im.BatchResult, what: str) -> None:
    for name in (*OUTPUT_FIELDS, "state_final"):
        got, want = res.outputs[controller][name], getattr(batch, name)
        assert np.array_equal(got, want, equal_nan=True), f"{what}, {controller}: {name}"


def test_rows_equal_batch_sim_with_the_sampled_conditions(stressed):
    idx = np.arange(N)
    plain = sweep(N, chunk_size=N, controllers=("ii", "bs"), **BASE)
    # the same theta, x0, theta_hat0 as without conditions
    for attr in ("theta", "x0", "theta_hat0"):
        assert np.array_equal(getattr(stressed, attr), getattr(plain, attr))
    cond = sample_conditions(BASE["seed"], idx, CONDITIONS)
    assert np.array_equal(stressed.plant_factor, cond["plant_factor"])
    assert np.array_equal(stressed.u_max, cond["u_max"])
    assert np.array_equal(stressed.disturbance, cond["disturbance"])
    true = plant_row(PLANT) * cond["plant_factor"]
    assert np.array_equal(stressed.plant_true, true)
    for c in ("ii", "bs"):
        batch = direct(
            stressed, c, plant_true=true, u_max=cond["u_max"], disturbance=cond["disturbance"]
        )
        assert_rows(stressed, c, batch, "all conditions")
        assert not np.array_equal(
            stressed.outputs[c]["iae"], plain.outputs[c]["iae"], equal_nan=True
        )
        # the plant never received more than its bound, and the bound was reached
        peak = stressed.outputs[c]["u_peak"]
        assert np.all(peak <= cond["u_max"])
        assert np.any(peak == cond["u_max"])
    statuses = np.concatenate([stressed.outputs[c]["status"] for c in ("ii", "bs")])
    assert (statuses == 0).any() and (statuses != 0).any()


@pytest.mark.parametrize("name", list(CONDITIONS))
def test_each_condition_alone_reaches_the_core(name):
    law = CONDITIONS[name]
    res = sweep(12, chunk_size=5, controllers=("bs",), **BASE, **{name: law})
    plain = sweep(12, chunk_size=5, controllers=("bs",), **BASE)
    values = sample_conditions(BASE["seed"], np.arange(12), {name: law})[name]
    arg = {"plant_factor": "plant_true"}.get(name, name)
    if name == "plant_factor":
        values = plant_row(PLANT) * values
    assert_rows(res, "bs", direct(res, "bs", **{arg: values}), name)
    moved = not np.array_equal(res.outputs["bs"]["iae"], plain.outputs["bs"]["iae"], equal_nan=True)
    assert moved, name
    assert set(res.conditions) == {name}


def test_constant_conditions_and_an_infinite_bound():
    res = sweep(
        10,
        controllers=("ii",),
        **BASE,
        plant_factor=(1.0, 1.2, 0.9, 1.0, 1.1, 1.0),
        u_max=math.inf,
        disturbance=(0.1, 0.05, 2.0),
    )
    true = plant_row(PLANT) * np.array([1.0, 1.2, 0.9, 1.0, 1.1, 1.0])
    batch = direct(
        res, "ii", plant_true=np.tile(true, (10, 1)), disturbance=np.tile([0.1, 0.05, 2.0], (10, 1))
    )
    assert_rows(res, "ii", batch, "constants")  # u_max = inf clips nothing
    assert np.all(res.u_max == math.inf)
    # unit factors and no load: exactly the nominal sweep
    unit = sweep(10, controllers=("ii",), **BASE, plant_factor=(1.0,) * 6, disturbance=(0, 0, 0))
    nominal = sweep(10, controllers=("ii",), **BASE)
    for name, arr in nominal.outputs["ii"].items():
        assert np.array_equal(unit.outputs["ii"][name], arr, equal_nan=True), name


@pytest.mark.parametrize("chunk_size", [1, 7])
def test_rows_do_not_depend_on_chunks_or_n(stressed, chunk_size):
    again = sweep(N, chunk_size=chunk_size, controllers=("ii", "bs"), **BASE, **CONDITIONS)
    assert again.equals(stressed)
    short = sweep(9, chunk_size=4, controllers=("ii", "bs"), **BASE, **CONDITIONS)
    for name, arr in short.conditions.items():
        assert np.array_equal(arr, stressed.conditions[name][:9])
    for c in short.controllers:
        for name, arr in short.outputs[c].items():
            assert np.array_equal(arr, stressed.outputs[c][name][:9], equal_nan=True)


def test_table_parquet_and_plot_carry_the_conditions(stressed, tmp_path):
    import io

    import pandas as pd

    df = stressed.to_pandas()
    assert tuple(df.columns) == table_columns(stressed.config)
    ii = df[df["controller"] == "ii"]
    for name, cols in CONDITION_COLUMNS.items():
        values = stressed.conditions[name].reshape(N, -1)
        for j, col in enumerate(cols):
            assert np.array_equal(ii[col].to_numpy(), values[:, j])
    out = tmp_path / "run"
    res = sweep(N, chunk_size=8, out=out, controllers=("ii", "bs"), **BASE, **CONDITIONS)
    assert res.equals(stressed)
    assert SweepResult.load(out).equals(stressed)
    table = pd.read_parquet(out / "parts")
    assert set(table.columns) == set(df.columns)
    fig = stressed.plot()
    titles = {ax.get_title() for ax in fig.axes if ax.get_visible()}
    want = {f"success vs {c}" for c in ("theta1", "x1_0", "u_max", "d0", "omega")}
    want |= {f"success vs factor_{p}" for p in PLANT_FIELDS}
    assert want <= titles
    assert "u_max uniform on [0.5, 3] V" in fig.get_suptitle()
    fig.savefig(io.BytesIO(), format="png")
    # a constant condition gets no panel, a plain sweep none of these columns
    const = sweep(8, controllers=("ii",), **BASE, u_max=2.0)
    titles = {ax.get_title() for ax in const.plot().axes if ax.get_visible()}
    assert "success vs u_max" not in titles
    assert tuple(sweep(4, controllers=("ii",), **BASE).to_pandas().columns) == COLUMNS


def test_resume_with_conditions_and_refusal_of_a_changed_one(stressed, tmp_path):
    out = tmp_path / "run"
    kwargs = dict(controllers=("ii", "bs"), **BASE, **CONDITIONS)
    sweep(N, chunk_size=8, out=out, **kwargs)
    parts = sorted((out / "parts").glob("part-*.parquet"))
    parts[2].unlink()
    resumed = sweep(N, out=out, resume=True, **kwargs)
    assert resumed.equals(stressed)
    changes = [
        ({"u_max": Uniform([0.5], [2.5])}, "u_max.high"),
        ({"u_max": 3.0}, "u_max"),
        ({"disturbance": (0.0, 0.0, 1.0)}, "disturbance"),
        ({"plant_factor": None}, "plant_factor: stored"),
        ({"plant_factor": Uniform((0.8,) * 6, (1.25,) * 6)}, "plant_factor.high"),
    ]
    for change, names in changes:
        with pytest.raises(SweepConfigError, match="configuration differs") as info:
            sweep(N, out=out, resume=True, **{**kwargs, **change})
        assert names in str(info.value), (change, str(info.value))
    plain = tmp_path / "plain"
    sweep(8, chunk_size=4, out=plain, controllers=("ii",), **BASE)
    with pytest.raises(SweepConfigError, match="u_max: stored '<absent>'"):
        sweep(8, out=plain, resume=True, controllers=("ii",), **BASE, u_max=1.0)


def test_replay_honours_the_conditions(stressed):
    from ii_manip.sweep import replay

    for i in (0, 13):
        traj = replay(stressed, i, controller="bs")
        assert traj.iae == stressed.outputs["bs"]["iae"][i]
        assert traj.t_reached == stressed.outputs["bs"]["t_reached"][i]
        assert np.nanmax(np.abs(traj.u)) <= stressed.u_max[i]
    by_seed = replay(
        BASE["seed"],
        13,
        controller="bs",
        theta=THETA,
        x0=X0,
        t_final=2.0,
        plant=PLANT,
        **CONDITIONS,
    )
    assert by_seed.iae == stressed.outputs["bs"]["iae"][13]


def test_cli_sweep_with_conditions(tmp_path, capsys):
    from ii_manip.cli import main

    out = tmp_path / "cli"
    argv = ["sweep", "--n", "12", "--controllers", "ii", "--seed", "4", "--t-final", "2"]
    argv += ["--plant-tolerance", "15", "--u-max", "2.5", "--disturbance", "0.1", "-0.1", "2"]
    argv += ["--chunk-size", "5", "--out", str(out), "--no-progress"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "conditions: plant factors" in text and "u_max = 2.5 V" in text
    loaded = SweepResult.load(out)
    share = 15 / 100
    expected = sweep(
        12,
        controllers=("ii",),
        seed=4,
        t_final=2.0,
        chunk_size=5,
        progress=False,
        plant_factor=Uniform((1.0 - share,) * 6, (1.0 + share,) * 6),
        u_max=2.5,
        disturbance=(0.1, -0.1, 2.0),
    )
    assert loaded.equals(expected)
    assert (out / "summary.png").stat().st_size > 0
    assert main([*argv, "--resume"]) == 0
    assert main([*argv, "--resume", "--u-max", "3"]) == 1  # the last --u-max counts
    assert "u_max: stored 2.5, requested 3.0" in capsys.readouterr().err


# ------------------------------------------------------------------------ region maps

ROA_THETA = np.array([0.1, 0.2, 0.3])
ROA_GRID = dict(x1_range=(-1.0, 1.0), x2_range=(-1.0, 1.0), resolution=(4, 3))
ROA_FACTORS = (0.9, 1.2, 1.1, 0.95, 1.05, 0.85)
ROA_CONDITIONS = dict(plant_factor=ROA_FACTORS, u_max=1.5, disturbance=(0.1, 0.1, 3.0))


def roa_direct(controller: str, **conditions) -> im.BatchResult:
    nx, ny = ROA_GRID["resolution"]
    g1, g2 = np.meshgrid(np.linspace(-1.0, 1.0, nx), np.linspace(-1.0, 1.0, ny))
    x0 = np.column_stack([g1.ravel(), g2.ravel(), np.zeros(g1.size)])
    return im.batch_sim(
        ROA_THETA, x0, np.zeros(3), controller=controller, t_final=3.0, plant=PLANT, **conditions
    )


def _map_fields(res) -> list[np.ndarray]:
    return [getattr(res, f) for f in ("status", "settling_time", "t_reached")]


@pytest.mark.parametrize("controller", ["ii", "bs"])
def test_roa_honours_its_constants(controller):
    true = im.PlantParams(**dict(zip(PLANT_FIELDS, plant_row(PLANT) * np.array(ROA_FACTORS))))
    #: batch_sim's argument for each condition of the map
    direct_args = {
        "plant_factor": {"plant_true": true},
        "u_max": {"u_max": 1.5},
        "disturbance": {"disturbance": np.array([0.1, 0.1, 3.0])},
    }
    grid = dict(**ROA_GRID, t_final=3.0, plant=PLANT)
    plain = roa(controller, ROA_THETA, "zero", **grid)
    full = roa(controller, ROA_THETA, "zero", **grid, **ROA_CONDITIONS)
    assert np.array_equal(full.plant_true, plant_row(true))
    assert full.u_max == 1.5 and full.disturbance.tolist() == [0.1, 0.1, 3.0]
    cases = [("all", full, {k: v for d in direct_args.values() for k, v in d.items()})]
    for name, value in ROA_CONDITIONS.items():
        cases.append(
            (name, roa(controller, ROA_THETA, "zero", **grid, **{name: value}), direct_args[name])
        )
    for what, res, kwargs in cases:
        batch = roa_direct(controller, **kwargs)
        for field, got in zip(("status", "settling_time", "t_reached"), _map_fields(res)):
            want = getattr(batch, field).reshape(got.shape)
            assert np.array_equal(got, want, equal_nan=True), (what, field)
        same = all(
            np.array_equal(a, b, equal_nan=True)
            for a, b in zip(_map_fields(res), _map_fields(plain))
        )
        assert not same, f"{what}: the map did not change"


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"plant_factor": FACTORS}, TypeError, "plant_factor: a region map takes 6"),
        ({"plant_factor": (1.0, 1.0)}, ValueError, "plant_factor must have shape"),
        ({"plant_factor": (1.0, 0.0, 1.0, 1.0, 1.0, 1.0)}, ValueError, "factor of M"),
        ({"u_max": 0.0}, ValueError, "u_max must be positive"),
        ({"u_max": U_MAX}, TypeError, "u_max: a region map"),
        ({"disturbance": (0.0, 1.0)}, ValueError, "disturbance must have shape"),
        ({"disturbance": (0.0, 1.0, float("nan"))}, ValueError, "disturbance must be finite"),
    ],
)
def test_roa_refuses_bad_constants(kwargs, error, match):
    with pytest.raises(error, match=match):
        roa("ii", ROA_THETA, "zero", **ROA_GRID, **kwargs)


def test_cli_roa_with_conditions(tmp_path, capsys):
    from ii_manip.cli import main

    data = tmp_path / "map.npz"
    argv = ["roa", "--controllers", "bs", "--grid", "4", "3", "--x1-range", "-1", "1"]
    argv += ["--x2-range", "-1", "1", "--t-final", "3", "--plant-factor"]
    argv += [str(f) for f in ROA_FACTORS]
    argv += ["--u-max", "1.5", "--disturbance", "0.1", "0.1", "3", "--data", str(data)]
    argv += ["--no-progress"]
    assert main(argv) == 0
    assert "conditions: plant factors" in capsys.readouterr().out
    want = roa("bs", ROA_THETA, "zero", **ROA_GRID, t_final=3.0, **ROA_CONDITIONS)
    assert np.array_equal(np.load(data)["status_bs"], want.status)
