#!/bin/sh
# Regenerates include/pkcal.h from crates/pkcal-ffi with cbindgen and fails if the committed
# header differs (CI). With --write, replaces the committed header instead.
# Installs cbindgen (cargo install --locked) when it is missing.
set -eu
root=$(cd "$(dirname "$0")/../.." && pwd)
crate="$root/crates/pkcal-ffi"
header="$root/include/pkcal.h"
if ! command -v cbindgen >/dev/null 2>&1; then
    echo "check-header: installing cbindgen" >&2
    cargo install --locked cbindgen
fi
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
cbindgen --quiet --config "$crate/cbindgen.toml" --crate pkcal-ffi --output "$tmp" "$crate"
if [ "${1:-}" = "--write" ]; then
    mkdir -p "$(dirname "$header")"
    cp "$tmp" "$header"
    echo "check-header: wrote $header"
    exit 0
fi
if ! diff -u "$header" "$tmp"; then
    echo "check-header: include/pkcal.h differs from what cbindgen generates; run crates/pkcal-ffi/check-header.sh --write and commit it" >&2
    exit 1
fi
echo "check-header: include/pkcal.h is up to date"
