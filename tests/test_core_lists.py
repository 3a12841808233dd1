"""The lists the compiled core exports (methods, outputs, statuses, version) and the places of
the Python package that must agree with them."""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

import ii_manip as im
import numpy as np
import pytest
from ii_manip import _ii_core, status
from ii_manip.plotting.roa import STATUS_COLORS
from ii_manip.simulate import _FIELDS

ROOT = Path(__file__).resolve().parents[1]
THETA = np.array([0.1, 0.2, 0.3])
X0 = np.array([0.3, -0.2, 0.1])


def _core_batch(method: str = "rk4", t_eval: np.ndarray | None = None) -> dict:
    """``_ii_core.batch_sim`` called directly (the public batch_sim checks the method first)."""
    return _ii_core.batch_sim(
        np.array([THETA]),
        np.array([X0]),
        np.zeros((1, 3)),
        controller="ii",
        gains=None,
        plant=im.PlantParams().as_tuple(),
        method=method,
        t_final=0.2,
        rtol=1e-6,
        atol=1e-9,
        dt=1e-2,
        min_step=0.0,
        max_steps=None,
        t_eval=t_eval,
        diverge_above=1e4,
        num_threads=1,
    )


# ------------------------------------------------------------------------------------- methods


@pytest.mark.parametrize("method", _ii_core.METHODS)
def test_every_method_of_the_list_runs(method):
    out = _core_batch(method)
    assert out["status"].tolist() == [0]
    assert out["n_steps"][0] > 0


def test_the_core_names_the_methods_when_refusing_one():
    with pytest.raises(ValueError) as info:
        _core_batch("euler")
    message = str(info.value)
    assert message.startswith('method: unknown method "euler"')
    assert all(f'"{m}"' in message for m in _ii_core.METHODS)


# ------------------------------------------------------------------------------------- outputs


def test_batch_outputs_come_in_the_order_of_output_fields():
    fields = list(_ii_core.OUTPUT_FIELDS)
    assert list(_core_batch(t_eval=np.array([0.0, 0.1, 0.2]))) == fields
    assert list(_core_batch()) == [f for f in fields if f not in ("states", "u")]
    assert _FIELDS == {*fields, "t"}


# --------------------------------------------------------------------------------------- metrics


def test_metrics_are_the_cores_list_everywhere():
    from ii_manip.studies.paper import METRIC_FIELDS
    from ii_manip.sweep.result import METRICS as SWEEP_METRICS

    fields = list(_ii_core.OUTPUT_FIELDS)
    start = fields.index(_ii_core.METRICS[0])
    assert tuple(fields[start : start + len(_ii_core.METRICS)]) == _ii_core.METRICS
    assert im.METRICS == SWEEP_METRICS == METRIC_FIELDS == _ii_core.METRICS
    res = im.batch_sim(THETA, X0, controller="ii", t_final=0.2)
    assert tuple(res.metrics()) == _ii_core.METRICS


# --------------------------------------------------------------------------------------- version


def _workspace_version() -> str:
    cargo = (ROOT / "Cargo.toml").read_text()
    workspace = cargo[cargo.index("[workspace.package]") :]
    return re.search(r'^version\s*=\s*"([^"]+)"', workspace, re.MULTILINE).group(1)


def test_core_version_is_the_workspaces():
    assert _ii_core.__version__ == _workspace_version()
    assert metadata.version("ii_manip") == _workspace_version()


def test_pyproject_takes_its_version_from_cargo():
    text = (ROOT / "pyproject.toml").read_text()
    project = text[text.index("[project]") : text.index("\n[", text.index("[project]") + 1)]
    assert re.search(r'^dynamic\s*=\s*\[[^]]*"version"', project, re.MULTILINE)
    assert not re.search(r"^version\s*=", project, re.MULTILINE)


def test_package_version_is_the_cores(capsys):
    from ii_manip.cli import main

    assert im.__version__ == _ii_core.__version__
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.split() == ["ii-manip", _ii_core.__version__]


# ------------------------------------------------------------------------------------ statuses


def test_status_is_the_cores_list():
    assert tuple(s.name for s in im.Status) == _ii_core.STATUS_NAMES
    assert [int(s) for s in im.Status] == list(range(len(_ii_core.STATUS_NAMES)))


def test_status_out_of_step_with_the_core_is_refused(monkeypatch):
    status._check_against_core()
    monkeypatch.setattr(_ii_core, "STATUS_NAMES", (*_ii_core.STATUS_NAMES, "NEW"))
    with pytest.raises(ImportError, match="NEW"):
        status._check_against_core()


def test_region_maps_have_a_colour_for_every_failure():
    assert set(STATUS_COLORS) == {"OK, not settled", *_ii_core.STATUS_NAMES[1:]}
