#!/usr/bin/env bash
# Beyond the paper (issue 14): what class weights, latent standardisation and validation
# subjects with early stopping change, each on the same frozen autoencoder (fl-sim
# --autoencoder: only the classifier trains, so every variant costs minutes). Not run in CI.
#
#   bench/fl/classifier_variants.sh PREP AUTOENCODER_RUN WORK [fl-sim flags...]
#   bench/fl/classifier_variants.sh --smoke WORK   (SisFall's two-subject subset: a 2-round
#       autoencoder, 2 classifier epochs; L has one subject, so no validation variants)
#
# PREP: sisfall-prep output; AUTOENCODER_RUN: an fl-sim output folder (its model/). Each
# variant's folder gets time.txt (GNU time -v) beside fl-sim's outputs. VARIANTS="balanced
# standardized" runs only those (default: baseline balanced standardized validation all).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
bin=$bench_bin
if [ "$bench_smoke" = 1 ]; then
  work="$1"
  shift
  rm -rf "$work" && mkdir -p "$work"
  prep="$work/prep" ae="$work/autoencoder"
  "$bin" sisfall-prep --quiet --input "$bench_repo/../shared/data/sisfall/subset" --out "$prep" \
    --labeled-fraction 0.5 --test-fraction 0 >/dev/null
  "$bin" fl-sim --quiet --data "$prep" --out "$ae" --rounds 2 --classifier-epochs 1 >/dev/null
  set -- --classifier-epochs 2
  VARIANTS=${VARIANTS:-baseline balanced standardized}
else
  prep="$1" ae="$2" work="$3"
  shift 3
fi
mkdir -p "$work"
variant() {
  local name="$1"; shift
  case " ${VARIANTS:-baseline balanced standardized validation all} " in
    *" $name "*) ;;
    *) return ;;
  esac
  [ -f "$work/$name/manifest.json" ] && { echo "== $name: kept"; return; }
  echo "== $name $(date -u +%FT%TZ): $*"
  /usr/bin/time -v -o "$work/$name.time.txt" "$bin" fl-sim --quiet --json --threads 1 \
    --data "$prep" --autoencoder "$ae" --out "$work/$name" "$@" > "$work/$name.summary.json"
  mv "$work/$name.time.txt" "$work/$name/time.txt"
}
variant baseline "$@"
variant balanced --class-weight balanced "$@"
variant standardized --standardize-latents "$@"
variant validation --validation-subjects 3 --patience 10 "$@"
variant all --class-weight balanced --standardize-latents --validation-subjects 3 --patience 10 "$@"
