#!/usr/bin/env bash
# FoldMold against Blender's Export Paper Model add-on, side by side in one run, on the same meshes with the same
# sheet (A4 portrait, 210 x 297 mm, 5 mm margin) and the same scale (largest dimension fitted to 150 mm).
#
#   bench/compare-blender.sh [--epm-timeout SECONDS] [--runs N] [--no-epm] [MESH ...]
#
# Without meshes it runs the shared meshes, FoldMold's examples and the generated bench meshes (made first if
# missing). Needs `target/release/foldmold` (cargo build --release -p foldmold), python3, and for the add-on
# Debian's `blender` (which ships io_export_paper_model). Prints a Markdown table on stdout; progress on stderr.
#
# FoldMold: the whole run of `foldmold unfold MESH -o OUT.json --faces all --ribs 0 --no-compensation` (process
# start to JSON written; every face as modelled, without ribs and surface offset, as the add-on unfolds it), best
# of N runs (default 3), wall clock and CPU (user + sys); then one run at the default detail (the mesh simplified
# within the deviation budget, still without ribs and offset) for its island and sheet counts. Export Paper Model: one run of its export operator (unfold, tabs,
# page layout, PDF) timed inside Blender by bench/epm_unfold.py, so Blender's start-up and the import are not in
# it; a run that takes longer than the timeout (default 300 s, Blender's start-up included) shows as "> N s".
# The last two columns are how many times FoldMold's whole run fits in the add-on's unfold call (wall clock, and
# CPU: the fairer one on a loaded machine). Without `blender` on PATH the add-on's side is skipped (said on stdout
# and stderr) and FoldMold's times are still measured. FOLDMOLD=path runs another binary than
# target/release/foldmold.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
foldmold="${FOLDMOLD:-$root/target/release/foldmold}"
epm_timeout=300
runs=3
use_epm=1
meshes=()
while (($#)); do
    case "$1" in
        --epm-timeout) epm_timeout="$2"; shift 2 ;;
        --runs) runs="$2"; shift 2 ;;
        --no-epm) use_epm=0; shift ;;
        -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
        -*) echo "unknown option $1 (see --help)" >&2; exit 2 ;;
        *) meshes+=("$1"); shift ;;
    esac
done

if [[ ! -x "$foldmold" ]]; then
    echo "no $foldmold: build it first with: cargo build --release -p foldmold" >&2
    exit 1
fi
if ((use_epm)) && ! command -v blender >/dev/null; then
    # Still worth running: FoldMold's own times on the same meshes and settings.
    echo "Export Paper Model SKIPPED: no \`blender\` on PATH (apt-get install -y blender, which ships the add-on);" \
        "timing FoldMold alone" >&2
    echo "Export Paper Model: skipped (no \`blender\` on PATH)."
    echo
    use_epm=0
fi

if ((${#meshes[@]} == 0)); then
    bench="$root/target/bench-meshes"
    if [[ ! -f "$bench/scan-5800.obj" ]]; then
        echo "making the bench meshes in $bench" >&2
        (cd "$root" && cargo run -q -p foldmold-tests --bin gen-meshes -- --bench "$bench" >&2)
    fi
    meshes=(
        /work/shared/meshes/box_quad.obj /work/shared/meshes/cube_quad_ascii.ply
        /work/shared/meshes/cube_tri_binary.ply /work/shared/meshes/cylinder.obj
        /work/shared/meshes/sphere_with_hole.stl
        "$root/examples/planter.obj" "$root/examples/cup.obj" "$root/examples/grip.obj"
        "$bench/sphere-1k.obj" "$bench/torus-5k.obj" "$bench/scan-5800.obj" "$bench/sphere-10k.obj"
        "$bench/torus-20k.obj" "$bench/sphere-75k.obj" "$bench/sphere-100k.obj"
    )
fi

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# FoldMold, $runs times: prints "best_wall_ms best_cpu_ms" (CPU = user + sys of the process) and leaves the
# pattern in $work/fm.json and the report in $work/fm.log; fails with the report on stderr when foldmold does.
foldmold_runs() {
    python3 - "$runs" "$work" "$foldmold" "$1" "${2:-all}" <<'EOF'
import resource, subprocess, sys, time
runs, work, foldmold, mesh, faces = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
# Like the add-on: every face, no support ribs and no offset for the paper's thickness (it has neither).
cmd = [foldmold, "unfold", mesh, "-o", f"{work}/fm.json", "--sheet", "a4", "--margin", "5", "--fit-size", "150",
       "--ribs", "0", "--no-compensation"] + (["--faces", "all"] if faces == "all" else [])
walls, cpus = [], []
for _ in range(runs):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    with open(f"{work}/fm.log", "w") as log:
        rc = subprocess.run(cmd, stderr=log, stdout=subprocess.DEVNULL).returncode
    walls.append(time.perf_counter() - t)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    if rc != 0:
        sys.stderr.write(open(f"{work}/fm.log").read()[:500])
        sys.exit(1)
print(f"{min(walls) * 1e3:.0f} {min(cpus) * 1e3:.0f}")
EOF
}

# Faces, islands and sheets of the pattern in $work/fm.json.
pattern_counts() {
    python3 - "$work/fm.json" <<'EOF'
import json, sys
p = json.load(open(sys.argv[1]))
islands = sum(1 for piece in p["pieces"] if piece["kind"] == "island")
print(p["mesh"]["faces"], islands, p["pages"])
EOF
}

# One Export Paper Model run: prints its EPM_RESULT JSON, or nothing when it timed out.
epm_once() {
    local rc=0
    timeout "$epm_timeout" blender --background --factory-startup --python "$here/epm_unfold.py" -- \
        "$1" "$work/epm.pdf" --fit-size 150 >"$work/epm.log" 2>&1 || rc=$?
    if ((rc == 124)); then
        return 0
    fi
    grep -m1 '^EPM_RESULT ' "$work/epm.log" | cut -d' ' -f2- || {
        echo "blender failed on $1 (exit $rc):" >&2
        tail -5 "$work/epm.log" >&2
    }
}

if ((use_epm)); then
    versions="$(blender --background --factory-startup --python-expr \
        'import addon_utils, bpy; m = [m for m in addon_utils.modules() if m.__name__ == "io_export_paper_model"]; print("VERSIONS Blender", bpy.app.version_string, "/ Export Paper Model", ".".join(map(str, m[0].bl_info["version"])) if m else "not installed")' \
        2>/dev/null | grep -m1 '^VERSIONS ' | cut -d' ' -f2-)"
    echo "$versions; A4 portrait, 5 mm margin, fitted to 150 mm; FoldMold best of $runs runs; $(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"
    echo
    echo "| mesh | faces | FoldMold islands | sheets | ms (wall) | ms (CPU) | default detail: faces, islands, sheets | EPM islands | sheets | s (wall) | s (CPU) | EPM / FoldMold wall | CPU |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
else
    echo "FoldMold, A4 portrait, 5 mm margin, fitted to 150 mm; best of $runs runs; $(nproc) cores; $(date -u '+%Y-%m-%d %H:%M UTC')"
    echo
    echo "| mesh | faces | islands | sheets | ms (wall) | ms (CPU) | default detail: faces, islands, sheets |"
    echo "| --- | ---: | ---: | ---: | ---: | ---: | --- |"
fi

for mesh in "${meshes[@]}"; do
    name="$(basename "$mesh")"
    echo "$name: FoldMold" >&2
    if ! read -r wall_ms cpu_ms < <(foldmold_runs "$mesh"); then
        echo "| $name | – | foldmold failed: $(head -1 "$work/fm.log") |"
        continue
    fi
    read -r faces islands sheets < <(pattern_counts)
    fm="$islands | $sheets | $wall_ms | $cpu_ms"
    # The default detail: the mesh simplified within the deviation budget (one run, counts only).
    if runs=1 foldmold_runs "$mesh" default >/dev/null; then
        read -r dfaces dislands dsheets < <(pattern_counts)
        fm="$fm | $dfaces, $dislands, $dsheets"
    else
        fm="$fm | failed"
    fi
    if ((!use_epm)); then
        echo "| $name | $faces | $fm |"
        continue
    fi
    echo "$name: Export Paper Model" >&2
    result="$(epm_once "$mesh")"
    if [[ -z "$result" ]]; then
        epm="– | – | > $epm_timeout s | – | > $(python3 -c "print(f'{$epm_timeout * 1000 / max($wall_ms, 1):.0f}')")× | –"
    else
        epm="$(python3 - "$result" "$faces" "$wall_ms" "$cpu_ms" <<'EOF'
import json, sys
r = json.loads(sys.argv[1])
ratio = f'{r["unfold_s"] * 1000 / max(float(sys.argv[3]), 1):.0f}×'
cpu_ratio = f'{r["unfold_cpu_s"] * 1000 / max(float(sys.argv[4]), 1):.0f}×'
if r["error"]:
    islands = r["islands"] if r["islands"] is not None else "–"
    print(f'{islands} | failed: {r["error"]} | {r["unfold_s"]:.2f} | {r["unfold_cpu_s"]:.2f} | – | –')
else:
    print(f'{r["islands"]} | {r["pages"]} | {r["unfold_s"]:.2f} | {r["unfold_cpu_s"]:.2f} | {ratio} | {cpu_ratio}')
if str(r["faces"]) != sys.argv[2]:
    print(f'note: Blender imported {r["faces"]} faces, FoldMold {sys.argv[2]}', file=sys.stderr)
EOF
)"
    fi
    echo "| $name | $faces | $fm | $epm |"
done
