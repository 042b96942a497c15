#!/usr/bin/env bash
# The release `foldmold unfold` CLI on meshes of 100 to 100,000 faces: wall time, CPU and peak memory (RSS).
#
#   bench/cli-sizes.sh [--runs N] [MESH ...]
#
# Without meshes: the generated bench meshes (spheres of 100 to 100,000 faces, torus-5k and -20k, the scan-like
# blobs of 1,000 to 100,000 faces; made first if missing). Same settings as bench/compare-blender.sh: A4, 5 mm
# margin, fitted to 150 mm, no ribs, no compensation. Best of N runs (default 3) by CPU; peak RSS from
# `/usr/bin/time` (GNU time's %M, KiB) of the same run. Prints a Markdown table.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
foldmold="$root/target/release/foldmold"
runs=3
meshes=()
while (($#)); do
    case "$1" in
        --runs) runs="$2"; shift 2 ;;
        -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
        -*) echo "unknown option $1 (see --help)" >&2; exit 2 ;;
        *) meshes+=("$1"); shift ;;
    esac
done
[[ -x "$foldmold" ]] || { echo "no $foldmold: cargo build --release -p foldmold" >&2; exit 1; }
[[ -x /usr/bin/time ]] || { echo "no /usr/bin/time: apt-get install -y time" >&2; exit 1; }
if ((${#meshes[@]} == 0)); then
    bench="$root/target/bench-meshes"
    if [[ ! -f "$bench/scan-100k.obj" ]]; then
        (cd "$root" && cargo run -q -p foldmold-tests --bin gen-meshes -- --bench "$bench" >&2)
    fi
    for m in sphere-100 sphere-200 sphere-1k torus-5k scan-1k scan-5800 sphere-10k scan-10k torus-20k \
        sphere-75k sphere-100k scan-100k; do
        meshes+=("$bench/$m.obj")
    done
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "foldmold unfold, A4, 5 mm margin, fitted to 150 mm, --ribs 0 --no-compensation; best of $runs by CPU;" \
    "$(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"
echo
echo "| mesh | faces | islands | sheets | s (wall) | s (CPU) | peak RSS (MB) |"
echo "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"
for mesh in "${meshes[@]}"; do
    name="$(basename "$mesh")"
    echo "$name" >&2
    best=""
    for _ in $(seq "$runs"); do
        /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$foldmold" unfold "$mesh" -o "$work/p.json" \
            --sheet a4 --margin 5 --fit-size 150 --ribs 0 --no-compensation >/dev/null 2>"$work/log" || {
            echo "| $name | – | failed: $(grep -m1 -i error "$work/log") |"
            continue 2
        }
        read -r wall user sys rss <"$work/time"
        cpu="$(python3 -c "print(f'{$user + $sys:.2f}')")"
        if [[ -z "$best" ]] || python3 -c "import sys; sys.exit(0 if $cpu < ${best%% *} else 1)"; then
            best="$cpu $wall $rss"
        fi
    done
    read -r cpu wall rss <<<"$best"
    read -r faces islands sheets < <(python3 - "$work/p.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
print(p["mesh"]["faces"], sum(1 for x in p["pieces"] if x["kind"] == "island"), p["pages"])
PY
)
    echo "| $name | $faces | $islands | $sheets | $wall | $cpu | $((rss / 1024)) |"
done
