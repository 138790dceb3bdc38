#!/usr/bin/env bash
# The test suite: every Rust test in release mode, then the Python package
# (built with maturin into .venv, ruff-checked) and its pytest tests.
#   scripts/test.sh            both
#   scripts/test.sh rust       the Rust tests only (cargo test --release --workspace)
#   scripts/test.sh python     the Python tests only
# Before the Rust tests, scripts/install-test-deps.sh installs the system packages they need
# where missing (headless Chromium; Slurm and munge as root) with apt-get; opt out with
# STOPGO_SKIP_BROWSER_TESTS=1 and STOPGO_SKIP_SLURM_TEST=1 (that file says more).
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-all}"

if [ "$what" = all ] || [ "$what" = rust ]; then
  # Sourced: it exports PATH (sbin, for Slurm's daemons) and STOPGO_REQUIRE_SLURM.
  . scripts/install-test-deps.sh
  cargo test --release --workspace
fi

if [ "$what" = all ] || [ "$what" = python ]; then
  venv="${STOPGO_VENV:-.venv}"
  if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
  fi
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q "maturin>=1.16,<2" "ruff>=0.6"
  # The package in editable mode, built by maturin (release), with its test extras.
  "$venv/bin/python" -m pip install -q -e ".[test]"
  "$venv/bin/ruff" check python bench examples
  "$venv/bin/ruff" format --check python bench examples
  cargo build --release -p stopgo
  STOPGO_BIN="$PWD/target/release/stopgo" "$venv/bin/python" -m pytest -q python/tests
fi
