#!/usr/bin/env python3
"""Check the artifacts of ``make dist``: the sdist holds what a build needs and nothing else,
and the wheel is one abi3 manylinux2014 wheel holding the package only.

Usage: ``python scripts/check_dist.py [DIST_DIR]`` (default ``dist``). It prints the sdist's
files, then every problem found, and exits with status 1 if there is any.

The sdist may hold: the build files at its top (``pyproject.toml``, ``Cargo.toml``,
``Cargo.lock``, ``README.md``, ``LICENSE``, ``PKG-INFO``), the two crates as Cargo packages them
(manifests and Rust sources), and the Python package's sources under ``python/ii_manip``.
Anything else (the Python tests, benches and their results, docs and figures, build output)
is reported as unexpected. Every git-tracked file of the crates and of the Python package must
be in it, so that a new module cannot be left out unnoticed.
"""

from __future__ import annotations

import subprocess
import sys
import tarfile
import zipfile
from fnmatch import fnmatchcase
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

#: Paths (relative to the sdist's top directory) that the sdist may hold. ``*`` matches
#: within one path component, ``**/`` any number of directories.
SDIST_ALLOWED = (
    "PKG-INFO",
    "pyproject.toml",
    "Cargo.toml",
    "Cargo.lock",
    "README.md",
    "LICENSE",
    "crates/ii_core/Cargo.toml",
    "crates/ii_core/src/**/*.rs",
    "crates/ii_core/tests/*.rs",
    "crates/ii_core/benches/*.rs",
    "crates/ii_core/examples/*.rs",
    "crates/ii_py/Cargo.toml",
    "crates/ii_py/src/**/*.rs",
    "python/ii_manip/**/*.py",
    "python/ii_manip/**/*.pyi",
    "python/ii_manip/py.typed",
)

#: Files a build from the sdist cannot do without (checked even where git is unavailable).
SDIST_REQUIRED = (
    "PKG-INFO",
    "pyproject.toml",
    "Cargo.toml",
    "Cargo.lock",
    "README.md",
    "LICENSE",
    "crates/ii_core/Cargo.toml",
    "crates/ii_core/src/lib.rs",
    "crates/ii_py/Cargo.toml",
    "crates/ii_py/src/lib.rs",
    "python/ii_manip/__init__.py",
    "python/ii_manip/_ii_core.pyi",
    "python/ii_manip/py.typed",
)

#: The git-tracked files under these directories must all be in the sdist (when allowed).
SDIST_TRACKED = ("crates", "python/ii_manip")

#: The wheel's tags: CPython's stable ABI from 3.9 on, on x86-64 Linux with glibc 2.17 or later:
#: manylinux2014, under its legacy name and its PEP 600 one (a compressed tag set, whose order
#: does not matter; maturin writes the legacy name first).
WHEEL_PYTHON_ABI = ("cp39", "abi3")
WHEEL_PLATFORMS = frozenset({"manylinux_2_17_x86_64", "manylinux2014_x86_64"})
WHEEL_TAGS = "cp39-abi3-manylinux_2_17_x86_64.manylinux2014_x86_64"


def wheel_tags_ok(name: str) -> bool:
    """Whether the wheel file ``name`` has the tags of :data:`WHEEL_TAGS` (in any order)."""
    parts = name.removesuffix(".whl").split("-") if name.endswith(".whl") else []
    if len(parts) < 5:
        return False
    python, abi, platform = parts[-3:]
    return (python, abi) == WHEEL_PYTHON_ABI and set(platform.split(".")) == WHEEL_PLATFORMS


def _match(parts: list[str], pattern: list[str]) -> bool:
    """Component-wise glob match; a ``**`` component matches zero or more components."""
    if not pattern:
        return not parts
    if pattern[0] == "**":
        return any(_match(parts[i:], pattern[1:]) for i in range(len(parts) + 1))
    return bool(parts) and fnmatchcase(parts[0], pattern[0]) and _match(parts[1:], pattern[1:])


def allowed(path: str) -> bool:
    """Whether the sdist may hold ``path`` (relative to its top directory)."""
    return any(_match(path.split("/"), p.split("/")) for p in SDIST_ALLOWED)


def unexpected(paths: list[str]) -> list[str]:
    """The paths of ``paths`` the sdist must not hold."""
    return sorted(p for p in paths if not allowed(p))


def missing(paths: list[str], tracked: list[str] = ()) -> list[str]:
    """Required (and tracked, allowed) files that ``paths`` lacks."""
    need = set(SDIST_REQUIRED) | {t for t in tracked if allowed(t)}
    return sorted(need - set(paths))


def sdist_files(sdist: Path) -> list[str]:
    """The regular files of ``sdist``, relative to its single top directory."""
    with tarfile.open(sdist) as tar:
        names = [m.name for m in tar.getmembers() if m.isfile()]
    tops = {n.split("/", 1)[0] for n in names}
    if len(tops) != 1:
        raise ValueError(f"{sdist.name}: expected one top directory, found {sorted(tops)}")
    return sorted(n.split("/", 1)[1] for n in names if "/" in n)


def tracked_files() -> list[str]:
    """The git-tracked files under :data:`SDIST_TRACKED`, or [] outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO), "ls-files", "--", *SDIST_TRACKED],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    return out.split()


def check_wheel(wheel: Path) -> list[str]:
    """Problems of ``wheel``: its tags, and files outside the package and its dist-info."""
    problems = []
    if not wheel_tags_ok(wheel.name):
        problems.append(f"{wheel.name}: tags are not {WHEEL_TAGS}")
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
    dist_info = next((n.split("/")[0] for n in names if ".dist-info/" in n), "")
    for n in names:
        if not (n.startswith("ii_manip/") or n.startswith(dist_info + "/")):
            problems.append(f"{wheel.name}: unexpected file {n}")
    for need in ("ii_manip/_ii_core.abi3.so", f"{dist_info}/licenses/LICENSE"):
        if need not in names:
            problems.append(f"{wheel.name}: missing {need}")
    return problems


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    dist = Path(args[0]) if args else REPO / "dist"
    problems = []
    sdists = sorted(dist.glob("*.tar.gz"))
    wheels = sorted(dist.glob("*.whl"))
    if len(sdists) != 1:
        problems.append(f"{dist}: expected one sdist, found {[p.name for p in sdists]}")
    if len(wheels) != 1:
        problems.append(f"{dist}: expected one wheel, found {[p.name for p in wheels]}")
    for sdist in sdists:
        files = sdist_files(sdist)
        print(f"{sdist.name}: {len(files)} files")
        for f in files:
            print(f"  {f}")
        problems += [f"{sdist.name}: unexpected file {f}" for f in unexpected(files)]
        problems += [f"{sdist.name}: missing {f}" for f in missing(files, tracked_files())]
    for wheel in wheels:
        problems += check_wheel(wheel)
    for p in problems:
        print(f"check_dist: {p}", file=sys.stderr)
    if not problems:
        print(f"check_dist: {', '.join(p.name for p in sdists + wheels)} OK")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
