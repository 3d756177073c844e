#!/bin/sh
# Builds the release library (with `v1-maps`: the bench's map is version 1) and the probe
# (crates/pkcal-ffi/examples/probe.rs), which writes the very workload of benches/ffi.rs as
# files (the paper's machine and its nominal model, a bicubic map fitted to a 21 x 21 grid
# of noise-free measurements); compiles examples/c/bench.c with -O2 against the static
# library and runs it on those files.
# Compare with: cargo bench -p pkcal-ffi --bench ffi
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
cargo build --release --quiet -p pkcal-ffi --features v1-maps --lib --example probe
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$root/target/release/examples/probe" write "$dir"
gcc -O2 -Wall -Wextra -Werror -std=c11 -I"$root/include" "$root/examples/c/bench.c" \
    "$root/target/release/libpkcal_ffi.a" -lpthread -ldl -lm -o "$dir/bench"
"$dir/bench" "$dir/nominal.toml" "$dir/map.json" "$dir/real.toml"
