#!/usr/bin/env bash
# Whether a speed change left FoldMold's output alone: writes the pattern JSON of every shared mesh, real model
# and example at the default settings (`--fit-size 150 --sheet a4`: ribs 3,3,2 and compensation) and with
# `--ribs 0 --no-compensation`, and records their SHA-256; against a recorded run it says which differ.
#
#   bench/same-output.sh record DIR     # before a change: JSON and sums into DIR
#   bench/same-output.sh compare DIR    # after it: the same runs, compared with DIR's (exit 1 on a difference)
#
# Env: FOLDMOLD (default target/release/foldmold), RAYON_NUM_THREADS is passed through (compare 1 with 4 by
# recording with one and comparing with the other), SKIP (a regex of model names to leave out, e.g. 'ogre').
# Each run's wall time goes to DIR/times.tsv (record) or DIR/times-after.tsv (compare).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
foldmold="${FOLDMOLD:-$root/target/release/foldmold}"
mode="${1:-}"
dir="${2:-}"
if [[ "$mode" != record && "$mode" != compare ]] || [[ -z "$dir" ]]; then
    sed -n '2,10p' "$0" >&2
    exit 2
fi
[[ -x "$foldmold" ]] || { echo "no $foldmold: cargo build --release -p foldmold" >&2; exit 1; }

meshes=()
for m in /work/shared/meshes/*.obj /work/shared/meshes/*.ply /work/shared/meshes/*.stl \
    /work/shared/meshes/real/*.obj "$root"/examples/*.obj; do
    [[ -f "$m" ]] || continue
    name="$(basename "$m")"
    if [[ -n "${SKIP:-}" ]] && [[ "$name" =~ $SKIP ]]; then continue; fi
    meshes+=("$m")
done

if [[ "$mode" == record ]]; then
    out="$dir"
    times="$dir/times.tsv"
else
    out="$(mktemp -d)"
    trap 'rm -rf "$out"' EXIT
    times="$dir/times-after.tsv"
fi
mkdir -p "$out"
: >"$out/sums"
: >"$times"

run() { # mesh tag args...
    local mesh="$1" tag="$2"
    shift 2
    local json
    json="$out/$(basename "$mesh").$tag.json"
    local t0 t1 status=0
    t0=$(date +%s.%N)
    "$foldmold" unfold "$mesh" --fit-size 150 --sheet a4 "$@" -o "$json" >/dev/null 2>"$json.err" || status=$?
    t1=$(date +%s.%N)
    if ((status != 0)); then
        # A run that fails must fail the same way: its message is what is compared.
        printf '%s  %s\n' "$( (echo "exit $status"; cat "$json.err") | sha256sum | cut -d' ' -f1)" \
            "$(basename "$json")" >>"$out/sums"
    else
        printf '%s  %s\n' "$(sha256sum <"$json" | cut -d' ' -f1)" "$(basename "$json")" >>"$out/sums"
    fi
    printf '%s\t%s\t%.3f\n' "$(basename "$mesh")" "$tag" "$(echo "$t1 - $t0" | bc)" >>"$times"
    echo "$(basename "$mesh") $tag: $(echo "$t1 - $t0" | bc) s" >&2
}

for m in "${meshes[@]}"; do
    run "$m" default
    run "$m" bare --ribs 0 --no-compensation
done

if [[ "$mode" == record ]]; then
    echo "recorded $(wc -l <"$out/sums") outputs in $dir" >&2
    exit 0
fi
if diff <(sort -k2 "$dir/sums") <(sort -k2 "$out/sums") >&2; then
    echo "all $(wc -l <"$out/sums") outputs byte-for-byte the same as in $dir" >&2
else
    echo "outputs differ from $dir (see above; < recorded, > now)" >&2
    # Keep the differing files for a look.
    keep="$dir/after"
    mkdir -p "$keep"
    cp "$out"/*.json "$keep"/ 2>/dev/null || true
    echo "this run's JSON kept in $keep" >&2
    exit 1
fi
