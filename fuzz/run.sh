#!/usr/bin/env bash
# Bounded fuzzing of every parser: SECONDS_PER_TARGET (default 60) each, on the stable
# toolchain without a sanitizer (`-s none`), starting from the seeds in fuzz/seeds.
set -euo pipefail
cd "$(dirname "$0")"
seconds="${SECONDS_PER_TARGET:-60}"
command -v cargo-fuzz >/dev/null 2>&1 || cargo install --locked cargo-fuzz
cargo fuzz build -s none
for target in machine_toml scenario_toml measurement_csv map_json; do
  mkdir -p "corpus/$target"
  cp -n seeds/"$target"/* "corpus/$target/" 2>/dev/null || true
  echo "== fuzz $target for ${seconds}s"
  cargo fuzz run -s none "$target" "corpus/$target" -- -max_total_time="$seconds" -max_len=4096 2>&1 | grep -E "^Done|panicked|SUMMARY|crash" || true
  if ls "artifacts/$target"/crash-* >/dev/null 2>&1; then
    echo "fuzz $target found a crash: fuzz/artifacts/$target" >&2
    exit 1
  fi
done
