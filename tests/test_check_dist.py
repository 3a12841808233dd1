"""Tests of ``scripts/check_dist.py``, the check of ``make dist``'s artifacts, on small
hand-made archives (building the real ones is CI's job, in ``.ci/dist``)."""

from __future__ import annotations

import importlib.util
import io
import tarfile
import zipfile
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "check_dist.py"


@pytest.fixture(scope="module")
def check_dist():
    spec = importlib.util.spec_from_file_location("check_dist", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


GOOD_SDIST = [
    "PKG-INFO",
    "pyproject.toml",
    "Cargo.toml",
    "Cargo.lock",
    "README.md",
    "LICENSE",
    "crates/ii_core/Cargo.toml",
    "crates/ii_core/src/lib.rs",
    "crates/ii_core/src/batch/lanes/mod.rs",
    "crates/ii_core/tests/lanes.rs",
    "crates/ii_core/benches/core.rs",
    "crates/ii_py/Cargo.toml",
    "crates/ii_py/src/lib.rs",
    "python/ii_manip/__init__.py",
    "python/ii_manip/_ii_core.pyi",
    "python/ii_manip/py.typed",
    "python/ii_manip/sweep/runner.py",
]

GOOD_WHEEL = "ii_manip-0.1.0-cp39-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl"


def _sdist(path: Path, files: list[str]) -> Path:
    with tarfile.open(path, "w:gz") as tar:
        for name in files:
            data = b"x"
            info = tarfile.TarInfo(f"ii_manip-0.1.0/{name}")
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))
    return path


def _wheel(path: Path, files: list[str]) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        for name in files:
            zf.writestr(name, "x")
    return path


WHEEL_FILES = [
    "ii_manip/__init__.py",
    "ii_manip/_ii_core.abi3.so",
    "ii_manip-0.1.0.dist-info/METADATA",
    "ii_manip-0.1.0.dist-info/licenses/LICENSE",
]


def test_the_build_files_are_allowed(check_dist):
    assert check_dist.unexpected(GOOD_SDIST) == []
    assert check_dist.missing(GOOD_SDIST) == []


@pytest.mark.parametrize(
    "stray",
    [
        "tests/test_cli.py",
        "tests/data/reference.npz",
        "benches/RESULTS.md",
        "benches/run.py",
        "docs/fig2_states.png",
        "docs/errata.md",
        "target/release/lib_ii_core.so",
        "dist/ii_manip-0.1.0.tar.gz",
        "python/ii_manip/_ii_core.abi3.so",
        "python/ii_manip/__pycache__/cli.cpython-311.pyc",
        "python/ii_manip/data.csv",
        "crates/ii_core/src/notes.txt",
        "scripts/make_figures.sh",
        ".ci/run",
        "results/report.md",
    ],
)
def test_a_stray_file_is_flagged(check_dist, stray):
    assert check_dist.unexpected([*GOOD_SDIST, stray]) == [stray]


def test_a_missing_build_file_or_tracked_module_is_flagged(check_dist):
    files = [f for f in GOOD_SDIST if f != "Cargo.lock"]
    assert check_dist.missing(files) == ["Cargo.lock"]
    tracked = ["python/ii_manip/new_module.py", "crates/ii_core/src/lib.rs"]
    assert check_dist.missing(GOOD_SDIST, tracked) == ["python/ii_manip/new_module.py"]


def test_main_passes_good_artifacts_and_fails_on_a_stray_file(
    check_dist, tmp_path, capsys, monkeypatch
):
    _sdist(tmp_path / "ii_manip-0.1.0.tar.gz", GOOD_SDIST)
    _wheel(tmp_path / GOOD_WHEEL, WHEEL_FILES)
    # No tracked-file comparison here: the hand-made sdist holds only a sample of the package.
    monkeypatch.setattr(check_dist, "tracked_files", lambda: [])
    assert check_dist.main([str(tmp_path)]) == 0
    _sdist(tmp_path / "ii_manip-0.1.0.tar.gz", [*GOOD_SDIST, "benches/RESULTS.md"])
    assert check_dist.main([str(tmp_path)]) == 1
    assert "unexpected file benches/RESULTS.md" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("name", "files", "problem"),
    [
        (
            "ii_manip-0.1.0-cp311-cp311-manylinux_2_17_x86_64.manylinux2014_x86_64.whl",
            WHEEL_FILES,
            "tags",
        ),
        ("ii_manip-0.1.0-cp39-abi3-linux_x86_64.whl", WHEEL_FILES, "tags"),
        # Built against a newer glibc than 2.17: pip refuses it on RHEL 8, Ubuntu 20.04, ...
        ("ii_manip-0.1.0-cp39-abi3-manylinux_2_34_x86_64.whl", WHEEL_FILES, "tags"),
        ("ii_manip-0.1.0-cp39-abi3-manylinux_2_28_x86_64.whl", WHEEL_FILES, "tags"),
        (
            "ii_manip-0.1.0-cp39-abi3-manylinux_2_17_aarch64.manylinux2014_aarch64.whl",
            WHEEL_FILES,
            "tags",
        ),
        (GOOD_WHEEL, [*WHEEL_FILES, "tests/test_cli.py"], "unexpected file tests/test_cli.py"),
        (GOOD_WHEEL, WHEEL_FILES[:1] + WHEEL_FILES[2:], "missing ii_manip/_ii_core.abi3.so"),
        (GOOD_WHEEL, WHEEL_FILES[:-1], "missing ii_manip-0.1.0.dist-info/licenses/LICENSE"),
    ],
)
def test_wheel_problems_are_flagged(check_dist, tmp_path, name, files, problem):
    problems = check_dist.check_wheel(_wheel(tmp_path / name, files))
    assert len(problems) == 1 and problem in problems[0]


@pytest.mark.parametrize(
    "platform",
    [
        "manylinux2014_x86_64.manylinux_2_17_x86_64",
        "manylinux_2_17_x86_64.manylinux2014_x86_64",
    ],
)
def test_the_manylinux2014_tag_set_passes_in_either_order(check_dist, platform):
    assert check_dist.wheel_tags_ok(f"ii_manip-0.1.0-cp39-abi3-{platform}.whl")


@pytest.mark.parametrize(
    "name",
    [
        "ii_manip-0.1.0-cp39-abi3-manylinux2014_x86_64.whl",
        "ii_manip-0.1.0-cp39-abi3-manylinux_2_17_x86_64.manylinux_2_34_x86_64.whl",
        "ii_manip-0.1.0-cp39-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.tar.gz",
        "manylinux2014_x86_64.manylinux_2_17_x86_64.whl",
    ],
)
def test_a_partial_or_widened_tag_set_fails(check_dist, name):
    assert not check_dist.wheel_tags_ok(name)
