# Developer commands for ii_manip. `make help` lists them.
PYTHON ?= python3

.PHONY: help dev test test-rust test-python lint fmt bench bench-rust bench-peers figures docs dist check-dist clean

help:
	@echo "make dev          editable install (rebuilds the Rust extension)"
	@echo "make test         every test: cargo test + pytest (the README's test command)"
	@echo "make test-rust    cargo test of the core only"
	@echo "make test-python  pytest only (against the installed package)"
	@echo "make lint         rustfmt --check, clippy -D warnings, ruff, mypy, stubtest"
	@echo "make fmt          rustfmt and ruff format"
	@echo "make bench        Criterion benches and the peer comparison"
	@echo "make figures      regenerate the figures under docs/"
	@echo "make docs         the documentation site, running the examples (needs '.[docs]')"
	@echo "make dist         the abi3 wheel and the sdist, into dist/ (needs maturin)"
	@echo "make check-dist   list the sdist and check both artifacts (scripts/check_dist.py)"

dev:
	$(PYTHON) -m pip install --no-build-isolation -e '.[test]'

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

# One wheel for every CPython >= 3.9 (abi3), checked by maturin against the manylinux_2_34
# policy (glibc 2.34 symbols at most, no libraries outside it), and the sdist.
MATURIN ?= $(PYTHON) -m maturin
MANYLINUX ?= manylinux_2_34

dist:
	rm -rf dist
	$(MATURIN) build --release --locked --compatibility $(MANYLINUX) --auditwheel check --out dist
	$(MATURIN) sdist --out dist
	$(PYTHON) scripts/check_dist.py dist

check-dist:
	$(PYTHON) scripts/check_dist.py dist

clean:
	cargo clean
	rm -rf build dist .pytest_cache .hypothesis
	rm -rf docs/_build docs/generated docs/auto_examples docs/sg_execution_times.rst
