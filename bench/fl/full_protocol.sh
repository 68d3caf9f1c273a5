#!/usr/bin/env bash
# The SF2D table of issue 14 on full SisFall: the authors' protocol (their split, scaler and
# effective model) with and without L2, and the subject-independent protocol without L2, each
# FL (50 rounds) and CL (50 epochs). Not run in CI: about 1 h 40 min on 2 cores. fl-sim's
# default L2 is 0 since issue 14; every run names its L2.
#
#   bench/fl/full_protocol.sh SISFALL_ROOT WORK [RUN ...]
#
# RUN names (default all, in this order): authors-fl authors-cl si-fl-nol2 si-cl-nol2
# authors-fl-l2 authors-cl-l2; and, for the CL diagnosis's linear probes (not by default),
# si-cl-1ep, si-cl-10ep and their -nol2 twins (1 epoch + 5 classifier epochs, 10 + 20).
# Each run's folder gets time.txt (GNU time -v: wall time and
# peak RSS) beside fl-sim's outputs; an existing run folder is kept (delete it to rerun).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="${FALLTOOL:-${CARGO_TARGET_DIR:-$here/../../target}/release/falltool}"
sisfall="$1"
work="$2"
shift 2
runs=("$@")
[ ${#runs[@]} -gt 0 ] || runs=(authors-fl authors-cl si-fl-nol2 si-cl-nol2 authors-fl-l2 authors-cl-l2)
mkdir -p "$work"

prep() {
  local name="$1" preset="$2"
  [ -f "$work/$name/manifest.json" ] && return
  "$bin" sisfall-prep --quiet --input "$sisfall" --out "$work/$name" --preset "$preset" --force
}
prep prep-authors authors
prep prep-si paper

for run in "${runs[@]}"; do
  case "$run" in
    authors-fl) args=(--data "$work/prep-authors" --preset authors --mode fl) ;;
    authors-cl) args=(--data "$work/prep-authors" --preset authors --mode cl) ;;
    authors-fl-l2) args=(--data "$work/prep-authors" --preset authors --l2 0.01 --mode fl) ;;
    authors-cl-l2) args=(--data "$work/prep-authors" --preset authors --l2 0.01 --mode cl) ;;
    si-fl-nol2) args=(--data "$work/prep-si" --l2 0 --mode fl) ;;
    si-cl-nol2) args=(--data "$work/prep-si" --l2 0 --mode cl) ;;
    si-cl-1ep) args=(--data "$work/prep-si" --l2 0.01 --mode cl --epochs 1 --classifier-epochs 5) ;;
    si-cl-1ep-nol2) args=(--data "$work/prep-si" --l2 0 --mode cl --epochs 1 --classifier-epochs 5) ;;
    si-cl-10ep) args=(--data "$work/prep-si" --l2 0.01 --mode cl --epochs 10 --classifier-epochs 20) ;;
    si-cl-10ep-nol2) args=(--data "$work/prep-si" --l2 0 --mode cl --epochs 10 --classifier-epochs 20) ;;
    *) echo "unknown run $run" >&2; exit 2 ;;
  esac
  [ -f "$work/$run/manifest.json" ] && { echo "== $run: kept"; continue; }
  echo "== $run $(date -u +%FT%TZ): ${args[*]}"
  /usr/bin/time -v -o "$work/$run.time.txt" \
    "$bin" fl-sim --quiet --json --threads 2 --out "$work/$run" "${args[@]}" > "$work/$run.summary.json"
  mv "$work/$run.time.txt" "$work/$run/time.txt"
  grep -E "Elapsed|Maximum resident" "$work/$run/time.txt"
done
