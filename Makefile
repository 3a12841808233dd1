# Developer commands for ii_manip. `make help` lists them.
PYTHON ?= python3

.PHONY: help dev test test-rust test-python lint fmt bench bench-rust bench-peers figures docs dist dist-tools check-dist clean

help:
	@echo "make dev          editable install with the test and lint extras (rebuilds the extension)"
	@echo "make test         every test: cargo test + pytest (the README's test command)"
	@echo "make test-rust    cargo test of the core only"
	@echo "make test-python  pytest only (against the installed package)"
	@echo "make lint         rustfmt --check, clippy -D warnings, ruff, mypy, stubtest"
	@echo "make fmt          rustfmt and ruff format"
	@echo "make bench        Criterion benches and the peer comparison"
	@echo "make figures      regenerate the figures under docs/"
	@echo "make docs         the documentation site, running the examples (needs '.[docs]')"
	@echo "make dist         the abi3 manylinux2014 wheel and the sdist, into dist/"
	@echo "make dist-tools   install the pinned tools of make dist (maturin, ziglang, auditwheel)"
	@echo "make check-dist   list the sdist and check both artifacts (scripts/check_dist.py)"

dev:
	$(PYTHON) -m pip install --no-build-isolation -e '.[test,lint]'

test:
	$(PYTHON) -m pip install '.[test]' && cargo test --release -p ii_core && $(PYTHON) -m pytest

test-rust:
	cargo test --release -p ii_core

test-python:
	$(PYTHON) -m pytest

# The gates CI runs before the tests (.ci/run); the Python tools come from the `lint` extra
# (pip install '.[lint]'), and mypy and stubtest read the installed package.
lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --locked -- -D warnings
	$(PYTHON) -m ruff check python tests benches scripts examples docs/conf.py
	$(PYTHON) -m ruff format --check python tests benches scripts examples docs/conf.py
	$(PYTHON) -m mypy
	$(PYTHON) -m mypy.stubtest ii_manip._ii_core
	$(PYTHON) -m pytest -q -p no:cacheprovider tests/test_layout.py

fmt:
	cargo fmt --all
	$(PYTHON) -m ruff format python tests benches scripts examples docs/conf.py

bench: bench-rust bench-peers

bench-rust:
	cargo bench -p ii_core

bench-peers:
	$(PYTHON) benches/run.py

figures:
	bash scripts/make_figures.sh

# The documentation site, into docs/_build/html, from docs/ and the examples/ gallery (every
# example is run). Warnings are errors, and --keep-going reports all of them before failing.
SPHINXOPTS ?=
docs:
	$(PYTHON) -m sphinx -b html -W --keep-going $(SPHINXOPTS) docs docs/_build/html

# One wheel for every CPython >= 3.9 (abi3) on any x86-64 Linux with glibc 2.17 or later
# (manylinux2014), and the sdist.
#
# Why zig: a wheel runs only where the glibc is at least as new as the one it was linked
# against, and a native link here uses the build host's glibc (2.36 on Debian 12), which would
# tag the wheel manylinux_2_34 or later. The usual remedy, building inside the manylinux2014
# container, needs a container engine, which neither the developers' machines nor CI have.
# `maturin build --zig` links through zig's linker instead, against the glibc 2.17 symbol
# lists that zig ships, so the same build runs on any Linux host with Rust and pip; the Rust
# code and its runtime SIMD dispatch (AVX-512, AVX2, portable) are compiled as before.
# maturin then checks the wheel against the manylinux2014 policy (--auditwheel check: no
# symbol newer than glibc 2.17, no library outside the policy's list), and
# scripts/check_dist.py checks its tags and contents. .ci/dist also runs `auditwheel show`.
#
# The tools are pinned here and installed by `make dist-tools` (into $(PYTHON)'s environment):
# maturin 1.16.0 (within pyproject.toml's build-system range), ziglang 0.15.2 (the zig this
# build was checked with, under Rust 1.95: its wheel fits manylinux_2_17 by auditwheel) and
# auditwheel 6.8.2. A build from scratch takes about 12 CPU-minutes (deps, crates, fat LTO).
MATURIN ?= $(PYTHON) -m maturin
MANYLINUX ?= manylinux2014
DIST_TOOLS = maturin==1.16.0 ziglang==0.15.2 auditwheel==6.8.2

dist-tools:
	$(PYTHON) -m pip install --quiet $(DIST_TOOLS)

dist:
	rm -rf dist
	$(MATURIN) build --profile wheel --locked --zig --compatibility $(MANYLINUX) --auditwheel check --out dist
	$(MATURIN) sdist --out dist
	$(PYTHON) scripts/check_dist.py dist

check-dist:
	$(PYTHON) scripts/check_dist.py dist

clean:
	cargo clean
	rm -rf build dist .pytest_cache .hypothesis
	rm -rf docs/_build docs/generated docs/auto_examples docs/sg_execution_times.rst
