#!/usr/bin/env bash
# Runs each fuzz target for SECONDS, one after another, one process each (-jobs=1 -workers=1).
#
#   fuzz/run.sh SECONDS [TARGET...]     e.g. fuzz/run.sh 150, or fuzz/run.sh 60 mesh_obj unfold
#   KEEP_GOING=1 fuzz/run.sh ...        go on after a finding (libFuzzer fork mode), to collect several
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`). Only the stable toolchain is assumed: cargo-fuzz passes nightly
# flags to rustc, so this script sets RUSTC_BOOTSTRAP=1. Corpora grow in fuzz/corpus/TARGET (seeded from
# fuzz/seeds/TARGET, the meshes of ../shared/meshes and examples/); findings land in fuzz/artifacts/TARGET;
# libFuzzer's output of each run in fuzz/logs/TARGET.log. Dictionaries of each format's words: fuzz/dicts/.
set -euo pipefail

secs=${1:?usage: fuzz/run.sh SECONDS [TARGET...]}
shift
here=$(cd "$(dirname "$0")" && pwd)
root=$(dirname "$here")
cd "$here"
export RUSTC_BOOTSTRAP=1

all=(mesh_obj mesh_stl mesh_ply settings_json pattern_json grbl_line grbl_status gpgl_reply unfold)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all[@]}")

# Longest input per target: meshes up to 64 KiB (the largest seed mesh is 60 KB), short lines for devices.
max_len() {
    case $1 in
        mesh_*) echo 65536 ;;
        settings_json | pattern_json) echo 16384 ;;
        grbl_*) echo 512 ;;
        gpgl_reply) echo 1024 ;;
        unfold) echo 128 ;;
    esac
}

# A dictionary of the format's words, when there is one.
dict() {
    case $1 in
        mesh_obj) echo dicts/obj.dict ;;
        mesh_stl) echo dicts/stl.dict ;;
        mesh_ply) echo dicts/ply.dict ;;
        settings_json | pattern_json) echo dicts/json.dict ;;
        grbl_*) echo dicts/grbl.dict ;;
        gpgl_reply) echo dicts/gpgl.dict ;;
    esac
}

seed() {
    local t=$1 dir=corpus/$1
    mkdir -p "$dir" "artifacts/$t" logs
    cp -n seeds/"$t"/* "$dir"/ 2>/dev/null || true
    local shared=$root/../shared/meshes
    [ -d "$shared" ] || shared=/work/shared/meshes
    case $t in
        mesh_obj) cp -n "$shared"/*.obj "$root"/examples/*.obj "$dir"/ 2>/dev/null || true ;;
        mesh_stl) cp -n "$shared"/*.stl "$dir"/ 2>/dev/null || true ;;
        mesh_ply) cp -n "$shared"/*.ply "$dir"/ 2>/dev/null || true ;;
    esac
}

# Release build with debug assertions (overflow checks) and AddressSanitizer (reports single huge allocations).
cargo fuzz build -O -a

for t in "${targets[@]}"; do
    seed "$t"
    echo "== $t: $secs s"
    status=0
    # -timeout: one input running over 10 s is an endless run; -rss_limit_mb / -malloc_limit_mb: memory.
    d=$(dict "$t")
    # KEEP_GOING=1: fork mode, so a finding is saved and the run goes on to look for others.
    keep=()
    [ "${KEEP_GOING:-0}" = 1 ] && keep=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
    cargo fuzz run -O -a "$t" "corpus/$t" -- ${d:+-dict="$d"} "${keep[@]}" \
        -max_total_time="$secs" -jobs=1 -workers=1 -max_len="$(max_len "$t")" \
        -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 -print_final_stats=1 \
        -artifact_prefix="artifacts/$t/" >/dev/null 2>&1 || status=$?
    # With -jobs, libFuzzer writes the run's output to fuzz-0.log in the working directory.
    [ -f fuzz-0.log ] && mv fuzz-0.log "logs/$t.log"
    grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb)|^#[0-9]+ *DONE|ERROR|SUMMARY" "logs/$t.log" | tail -6 || true
    echo "   corpus: $(ls "corpus/$t" | wc -l) inputs; findings: $(ls "artifacts/$t" | wc -l); exit $status"
done
