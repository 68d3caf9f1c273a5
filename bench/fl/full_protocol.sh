#!/usr/bin/env bash
# The SF2D table on full SisFall (issues 14 and 26): the authors' protocol (their split, scaler
# and effective model) and the subject-independent protocol, each FL (50 rounds) and CL (50
# epochs), for a list of training seeds. Not run in CI: FL takes about 5 min and CL 5–7 min per
# seed on 2 cores with AVX-512 (12–31 min on the AVX2 kernels). Every run names its L2 (fl-sim's
# default is 0 since issue 14).
#
#   bench/fl/full_protocol.sh [--seeds 42,43,...] [--records DIR] [--smoke] SISFALL_ROOT WORK [RUN ...]
#
# RUN names (default: authors-fl authors-cl si-fl-nol2 si-cl-nol2): also authors-fl-l2,
# authors-cl-l2, the paper-era widths (authors-fl-128, authors-cl-128: LSTM 128, batch 128),
# the authors-exact data (exact-fl, exact-cl: sisfall-prep --preset authors-exact), and the CL
# diagnosis's linear probes si-cl-1ep, si-cl-10ep and their -nol2 twins. --seeds is fl-sim's
# training seed (default 42); the data (sisfall-prep, seed 42) is the same for every seed.
#
# Each run writes WORK/RUN-sSEED/ and, once it has finished, its record into
# RECORDS/RUN-sSEED/ (default bench/fl/runs): metrics.json, model/config.json, manifest.json,
# timing.json, time.txt (GNU time -v: wall time and peak RSS), load.txt (the load average
# before and after, since a busy machine stretches the wall time) and build.txt (the binary's
# SHA-256 and the commit checked out when the run started; BUILD_COMMIT names the commit the
# binary was built from when that differs). An existing record is kept
# (delete it to rerun), so an interrupted campaign resumes where it stopped. bench/fl/table.py
# rebuilds BENCHMARKS.md's tables from the records.
#
# --smoke: CI's check that this script runs: 2 rounds / epochs and 2 classifier epochs, on
# whatever SISFALL_ROOT holds (a few trials).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="${FALLTOOL:-${CARGO_TARGET_DIR:-$here/../../target}/release/falltool}"
seeds=42
records="$here/runs"
smoke=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --records) records="$2"; shift 2 ;;
    --smoke) smoke=(--rounds 2 --epochs 2 --classifier-epochs 2); shift ;;
    *) break ;;
  esac
done
[ $# -ge 2 ] || { sed -n '8,9p' "$0" >&2; exit 2; }
sisfall="$1"
work="$2"
shift 2
runs=("$@")
[ ${#runs[@]} -gt 0 ] || runs=(authors-fl authors-cl si-fl-nol2 si-cl-nol2)
mkdir -p "$work" "$records"

prep() {
  local name="$1" preset="$2"
  [ -f "$work/$name/manifest.json" ] && return
  "$bin" sisfall-prep --quiet --input "$sisfall" --out "$work/$name" --preset "$preset" --force
}

for seed in ${seeds//,/ }; do
  for run in "${runs[@]}"; do
    case "$run" in
      authors-fl) data=prep-authors args=(--preset authors --mode fl) ;;
      authors-cl) data=prep-authors args=(--preset authors --mode cl) ;;
      authors-fl-l2) data=prep-authors args=(--preset authors --l2 0.01 --mode fl) ;;
      authors-cl-l2) data=prep-authors args=(--preset authors --l2 0.01 --mode cl) ;;
      authors-fl-128) data=prep-authors args=(--preset authors --lstm-units 128 --batch-size 128 --mode fl) ;;
      authors-cl-128) data=prep-authors args=(--preset authors --lstm-units 128 --batch-size 128 --mode cl) ;;
      exact-fl) data=prep-exact args=(--preset authors --mode fl) ;;
      exact-cl) data=prep-exact args=(--preset authors --mode cl) ;;
      si-fl-nol2) data=prep-si args=(--l2 0 --mode fl) ;;
      si-cl-nol2) data=prep-si args=(--l2 0 --mode cl) ;;
      si-cl-1ep) data=prep-si args=(--l2 0.01 --mode cl --epochs 1 --classifier-epochs 5) ;;
      si-cl-1ep-nol2) data=prep-si args=(--l2 0 --mode cl --epochs 1 --classifier-epochs 5) ;;
      si-cl-10ep) data=prep-si args=(--l2 0.01 --mode cl --epochs 10 --classifier-epochs 20) ;;
      si-cl-10ep-nol2) data=prep-si args=(--l2 0 --mode cl --epochs 10 --classifier-epochs 20) ;;
      *) echo "unknown run $run" >&2; exit 2 ;;
    esac
    case "$data" in
      prep-authors) prep prep-authors authors ;;
      prep-exact) prep prep-exact authors-exact ;;
      prep-si) prep prep-si paper ;;
    esac
    name="$run-s$seed"
    record="$records/$name"
    [ -f "$record/metrics.json" ] && { echo "== $name: recorded, kept"; continue; }
    echo "== $name $(date -u +%FT%TZ): ${args[*]} ${smoke[*]}"
    out="$work/$name"
    rm -rf "$out"
    before="$(cat /proc/loadavg)"
    /usr/bin/time -v -o "$work/$name.time.txt" \
      "$bin" fl-sim --quiet --json --threads 2 --seed "$seed" --data "$work/$data" --out "$out" \
      "${args[@]}" "${smoke[@]}" > "$work/$name.summary.json"
    after="$(cat /proc/loadavg)"
    mv "$work/$name.time.txt" "$out/time.txt"
    grep -E "Elapsed|Maximum resident" "$out/time.txt"
    # The record is assembled beside its final place and renamed, so that a record is whole.
    rm -rf "$record.part"
    mkdir -p "$record.part/model"
    cp "$out/metrics.json" "$out/manifest.json" "$out/timing.json" "$out/time.txt" "$record.part/"
    cp "$out/model/config.json" "$record.part/model/"
    printf 'before %s\nafter %s\n' "$before" "$after" > "$record.part/load.txt"
    printf 'binary %s\nsha256 %s\ncommit %s\n' "$("$bin" --version)" \
      "$(sha256sum "$bin" | cut -d' ' -f1)" \
      "${BUILD_COMMIT:-$(git -C "$here" describe --always --dirty 2>/dev/null || echo unknown)}" \
      > "$record.part/build.txt"
    mv "$record.part" "$record"
  done
done
