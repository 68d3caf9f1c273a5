#!/usr/bin/env bash
# Coverage-guided fuzzing of every parser (not run by CI): builds the targets with cargo fuzz
# (libFuzzer, nightly), seeds each corpus from the real files in ../shared/data and
# sample-data plus the committed fuzz/corpus, runs each target FUZZ_SECONDS (default 600),
# FUZZ_JOBS at a time (default 2), and prints per target: executions, coverage, crashes.
#
#   fuzz/run.sh                 every target
#   fuzz/run.sh mcap_stream …   only these
#   FUZZ_COMMIT=1 fuzz/run.sh   also replace fuzz/corpus/<target> by a small minimised set
#
# Crash inputs land in $FUZZ_WORK/artifacts/<target>/; minimise one with
# `cargo +nightly fuzz tmin -s none <target> <file>` and commit it under
# fuzz/regressions/<target>/, where `cargo test` replays it on stable.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
seconds="${FUZZ_SECONDS:-600}"
jobs="${FUZZ_JOBS:-2}"
work="${FUZZ_WORK:-/var/tmp/falltool-fuzz}"
target_dir="${FUZZ_TARGET_DIR:-/var/tmp/fuzz-target}"
shared="${SHARED:-$repo/../shared}"
bin="$target_dir/x86_64-unknown-linux-gnu/release"

cd "$here"
# No sanitizer: falltool has no unsafe parsing code of its own, and the targets look for
# panics, hangs (-timeout) and runaway memory (-rss_limit_mb), which need none.
cargo +nightly fuzz build -s none --target-dir "$target_dir" >&2
mapfile -t all < <(cargo +nightly fuzz list)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")

mkdir -p "$work"/{corpus,artifacts,logs} "/dev/shm/falltool-fuzz-tmp"
rm -rf "$work/seeds"
CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/var/tmp/falltool-target}" \
    cargo run --quiet --locked --all-features --manifest-path "$repo/Cargo.toml" --example fuzz-seeds -- \
    "$shared" "$repo/sample-data" "$work/seeds" >&2

run_one() {
    local t="$1"
    local corpus="$work/corpus/$t"
    mkdir -p "$corpus" "$work/artifacts/$t"
    cp -n "$work/seeds/$t"/* "$corpus"/ 2>/dev/null || true
    cp -n "$here/corpus/$t"/* "$corpus"/ 2>/dev/null || true
    # Fork mode keeps going after a crash, so one bug does not end the target's run early.
    TMPDIR=/dev/shm/falltool-fuzz-tmp "$bin/$t" "$corpus" -fork=1 \
        -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
        -artifact_prefix="$work/artifacts/$t/" \
        >"$work/logs/$t.log" 2>&1 || true
}
export -f run_one
export work here bin seconds
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'run_one {}'

printf '%-16s %12s %8s %8s %8s %s\n' target executions cov ft corpus artifacts
for t in "${targets[@]}"; do
    log="$work/logs/$t.log"
    last=$(grep -E '^#[0-9]+' "$log" | tail -1)
    execs=$(grep -oE '^#[0-9]+' <<<"$last" | tr -d '#')
    cov=$(grep -o 'cov: [0-9]*' <<<"$last" | awk '{print $2}')
    ft=$(grep -o 'ft: [0-9]*' <<<"$last" | awk '{print $2}')
    corp=$(grep -o 'corp: [0-9]*' <<<"$last" | awk '{print $2}')
    crashes=$(find "$work/artifacts/$t" -type f | wc -l)
    printf '%-16s %12s %8s %8s %8s %s\n' "$t" "${execs:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" "$crashes"
    if [ "${FUZZ_COMMIT:-0}" = 1 ]; then
        # The merged set covers what the whole corpus covers; its 40 smallest files are kept.
        merged="$work/merged/$t"
        rm -rf "$merged" && mkdir -p "$merged"
        TMPDIR=/dev/shm/falltool-fuzz-tmp "$bin/$t" -merge=1 -timeout=10 -rss_limit_mb=2048 \
            "$merged" "$work/corpus/$t" >/dev/null 2>&1 || true
        rm -rf "$here/corpus/$t" && mkdir -p "$here/corpus/$t"
        find "$merged" -type f -size -16k -printf '%s %p\n' | sort -n | awk 'NR <= 40' |
            while read -r _ f; do cp "$f" "$here/corpus/$t/"; done
    fi
done
