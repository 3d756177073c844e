#!/usr/bin/env bash
# CI of the Python binding, from a fresh machine (Rust and CPython ≥ 3.9 installed):
# a virtual environment with numpy, pytest and maturin; fmt and clippy of the binding's own
# workspace (the root workspace excludes it); the wheel built by maturin and installed; its
# type stubs checked against it (mypy stubtest); the `pkcal` CLI and the reference binary
# the tests compare with; then pytest.
#
#   crates/pkcal-py/ci.sh            # from anywhere
#
# Environment: PYTHON (default python3), VENV (default crates/pkcal-py/target/ci-venv),
# CARGO_TARGET_DIR (the binding's target dir, default crates/pkcal-py/target),
# PKCAL_ROOT_TARGET (the root workspace's target dir, default target/ at the root).
set -euo pipefail

CRATE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$CRATE/../.." && pwd)"
PY_TARGET="${CARGO_TARGET_DIR:-$CRATE/target}"
ROOT_TARGET="${PKCAL_ROOT_TARGET:-$ROOT/target}"
VENV="${VENV:-$PY_TARGET/ci-venv}"
PYTHON="${PYTHON:-python3}"

step() { printf '\n== %s\n' "$*"; }

step "virtual environment $VENV"
"$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet numpy pytest mypy "maturin>=1.9,<2"
export PYO3_PYTHON="$VENV/bin/python"

step "fmt and clippy of crates/pkcal-py (its own workspace)"
# The binding's own packages only: `--all` would also check the root crates it depends on
# by path, whose formatting is the root workspace's CI's to check.
(cd "$CRATE" && cargo fmt -p pkcal-py -p pkcal-py-reference -- --check)
(cd "$CRATE" && CARGO_TARGET_DIR="$PY_TARGET" cargo clippy --release --all-targets -- -D warnings)

step "wheel (maturin build --release)"
rm -rf "$PY_TARGET/wheels"
(cd "$CRATE" && CARGO_TARGET_DIR="$PY_TARGET" "$VENV/bin/maturin" build --release \
    --interpreter "$VENV/bin/python" --out "$PY_TARGET/wheels")
WHEEL="$(ls "$PY_TARGET"/wheels/pkcal-*.whl)"
"$VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps "$WHEEL"
"$VENV/bin/python" - <<'PY'
import importlib.resources, pkcal
files = {p.name for p in importlib.resources.files("pkcal").iterdir()}
missing = {"__init__.pyi", "py.typed"} - files
assert not missing, f"the wheel lacks {missing}"
print("installed pkcal", pkcal.__version__, "with", sorted(files))
PY

step "type stubs against the module (mypy stubtest) and the example and benchmark against them"
(cd "$PY_TARGET" && "$VENV/bin/python" -m mypy.stubtest pkcal --allowlist "$CRATE/stubtest-allowlist.txt")
"$VENV/bin/python" -m mypy --ignore-missing-imports --cache-dir "$PY_TARGET/mypy-cache" \
    "$ROOT/examples/python/workflow.py" "$CRATE/bench.py"

step "the pkcal CLI and the reference binary the tests compare with"
(cd "$ROOT" && CARGO_TARGET_DIR="$ROOT_TARGET" cargo build --release -p pkcal-cli)
(cd "$CRATE" && CARGO_TARGET_DIR="$PY_TARGET" cargo build --release -p pkcal-py-reference)
export PKCAL_BIN="$ROOT_TARGET/release/pkcal"
export PKCAL_REFERENCE="$PY_TARGET/release/pkcal-py-reference"

step "pytest"
cd "$CRATE"
"$VENV/bin/python" -m pytest -q -p no:cacheprovider --durations=10 tests
