# Developer commands for ii_manip. `make help` lists them.
PYTHON ?= python3

.PHONY: help dev test test-rust test-python lint fmt bench bench-rust bench-peers figures clean

help:
	@echo "make dev          editable install (rebuilds the Rust extension)"
	@echo "make test         every test: cargo test + pytest (the README's test command)"
	@echo "make test-rust    cargo test of the core only"
	@echo "make test-python  pytest only (against the installed package)"
	@echo "make lint         rustfmt --check, clippy -D warnings, ruff"
	@echo "make fmt          rustfmt and ruff format"
	@echo "make bench        Criterion benches and the peer comparison"
	@echo "make figures      regenerate the figures under docs/"

dev:
	$(PYTHON) -m pip install --no-build-isolation -e '.[test]'

test:
	$(PYTHON) -m pip install '.[test]' && cargo test --release -p ii_core && $(PYTHON) -m pytest

test-rust:
	cargo test --release -p ii_core

test-python:
	$(PYTHON) -m pytest

lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	ruff check python tests benches
	ruff format --check python tests benches

fmt:
	cargo fmt --all
	ruff format python tests benches

bench: bench-rust bench-peers

bench-rust:
	cargo bench -p ii_core

bench-peers:
	$(PYTHON) benches/run.py

figures:
	bash scripts/make_figures.sh

clean:
	cargo clean
	rm -rf build dist .pytest_cache .hypothesis
