# One command sets up and runs the default scenario; one sets up and runs the tests.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test test-slow lint bench bench-distributed clean images compose-test cli-doc

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,ros2]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/covtrack run scenarios/base.toml $(ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest -q $(ARGS)

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow $(ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

# docs/cli.md and README.md's command synopsis, from the argparse parsers (tests/test_cli_doc.py)
cli-doc: $(STAMP)
	$(BIN)/python -m covtrack.supervisor.cli_doc --write

# Benchmarks print tables (docs/performance.md, docs/ghs.md, docs/faults.md); none asserts times.
bench: $(STAMP)
	$(BIN)/python -m benchmarks.bench_core
	$(BIN)/python -m benchmarks.bench_ghs
	$(BIN)/python -m benchmarks.bench_frame
	$(BIN)/python -m benchmarks.bench_rerun

bench-distributed: $(STAMP)
	$(BIN)/python -m benchmarks.bench_wakeup
	$(BIN)/python -m benchmarks.bench_distributed
	$(BIN)/python -m benchmarks.bench_faults
	$(BIN)/python -m benchmarks.bench_security

# Docker (docs/deployment.md, "Docker compose"): covtrack-robot and covtrack-supervisor from
# wheels built here, on a debootstrapped Debian base (no registry needed); with a registry:
# make images BASE=python:3.11-slim. compose-test runs the base scenario in containers.
BASE ?= covtrack-base:bookworm
images:
	BASE=$(BASE) tools/docker-images.sh

compose-test: $(STAMP) images
	$(BIN)/python -m pytest -q -rs -m docker tests/test_docker.py $(ARGS)

# The layout map of docs/architecture.md, made from the tree (tests/test_docs.py checks it).
.PHONY: docs
docs:
	$(PY) -m tools.layout_map --write

clean:
	rm -rf $(VENV) build *.egg-info
