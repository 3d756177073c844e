#!/bin/sh
# Builds the release library and `pkcal`, makes the workload of benches/ffi.rs with the
# command line (the paper's machine, a bicubic map from a 21 x 21 grid, version 1: hence
# the library's `v1-maps` feature), compiles
# examples/c/bench.c with -O2 against the static library and runs it.
# Compare with: cargo bench -p pkcal-ffi --bench ffi
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
cargo build --release --quiet -p pkcal-ffi --features pkcal-ffi/v1-maps
cargo build --release --quiet -p pkcal-cli
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
pkcal="$root/target/release/pkcal"
"$pkcal" machine > "$dir/real.toml"
sed '/^\[errors\]/,$d' "$dir/real.toml" > "$dir/nominal.toml"
(
    cd "$dir"
    "$pkcal" plan --grid 21x21 --region 150,550,200,400 -o poses.csv > /dev/null
    "$pkcal" measure --machine real.toml --poses poses.csv -o meas.csv > /dev/null
    "$pkcal" calibrate --machine nominal.toml --measurements meas.csv -o map.json > /dev/null
)
gcc -O2 -Wall -Wextra -Werror -std=c11 -I"$root/include" "$root/examples/c/bench.c" \
    "$root/target/release/libpkcal_ffi.a" -lpthread -ldl -lm -o "$dir/bench"
"$dir/bench" "$dir/nominal.toml" "$dir/map.json" "$dir/real.toml"
