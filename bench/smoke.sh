#!/usr/bin/env bash
# Every benchmark script in smoke mode (tiny data, seconds each), so that none rots unnoticed:
# .ci/run runs this after the tests, with the test build's binary. A Python reference side
# whose packages are missing is reported as skipped by name; in CI (CI=true) that fails the
# run, except Keras (tensorflow-cpu is not installed by .ci/setup: FALLTOOL_KERAS_PYTHON).
#
#   bench/smoke.sh            (FALLTOOL: the binary; default the release build)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/lib.sh"
export FALLTOOL=$bench_bin FALLTOOL_BENCH_PYTHON BENCH_SMOKE=1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export BENCH_SKIPS=$work/skipped
: >"$BENCH_SKIPS"
run() {
  local name=$1; shift
  local start=$SECONDS
  echo "== $name"
  if ! "$@" >"$work/log" 2>&1; then
    cat "$work/log"
    echo "bench smoke: $name failed" >&2
    exit 1
  fi
  tail -n 3 "$work/log" | sed 's/^/   /'
  echo "   ($((SECONDS - start)) s)"
}
run "sisfall/run.sh" bash "$here/sisfall/run.sh"
run "fl/run.sh" bash "$here/fl/run.sh"
run "fl/full_protocol.sh + table.py" bash -c "
  bash '$here/fl/full_protocol.sh' --smoke --records '$work/records' \
    '$bench_repo/../shared/data/sisfall/subset' '$work/protocol' authors-fl si-cl-nol2 &&
  python3 '$here/fl/table.py' '$work/records'"
run "fl/classifier_variants.sh" bash "$here/fl/classifier_variants.sh" "$work/variants"
if bench_has_python "fl latent probes (latent_separability.py)" "$FALLTOOL_BENCH_PYTHON" numpy pyarrow safetensors; then
  run "fl/latent_separability.py" "$FALLTOOL_BENCH_PYTHON" "$here/fl/latent_separability.py" \
    "$work/variants/prep" "$work/variants/autoencoder/model"
fi
# The int16 replay on four trials of the subset (two wrap), against --preset authors-exact.
mkdir -p "$work/int16/SA01" "$work/int16/SE06"
for f in SA01/D01_SA01_R01 SA01/F01_SA01_R01 SE06/D01_SE06_R01 SE06/F01_SE06_R01; do
  cp "$bench_repo/../shared/data/sisfall/subset/$f.txt" "$work/int16/$f.txt"
done
if bench_has_python "sisfall int16 replay (authors_int16.py)" "$FALLTOOL_BENCH_PYTHON" numpy pandas; then
  run "sisfall/authors_int16.py + compare_int16.py" bash -c "
    '$FALLTOOL_BENCH_PYTHON' '$here/sisfall/authors_int16.py' '$work/int16' '$work/int16.json' \
      --trials-csv '$work/int16.csv' >/dev/null &&
    '$bench_bin' sisfall-prep --quiet --preset authors-exact --input '$work/int16' --out '$work/int16-prep' >/dev/null &&
    python3 '$here/sisfall/compare_int16.py' '$work/int16.csv' '$work/int16-prep' int16"
fi
run "fl/flower_round.sh" bash "$here/fl/flower_round.sh" "$work/flower"
run "fl/native_round.sh" bash "$here/fl/native_round.sh" "$work/native"
run "bag/run.sh" bash "$here/bag/run.sh"
run "heatmap/run.sh" bash "$here/heatmap/run.sh"
run "localizer/run.sh" bash "$here/localizer/run.sh"
run "vision/bench.sh" bash "$here/vision/bench.sh"
run "pipeline/run.sh" bash "$here/pipeline/run.sh"
skipped=$(grep -v '^keras$' "$BENCH_SKIPS" || true)
if [ -s "$BENCH_SKIPS" ]; then
  echo "skipped reference sides: $(paste -sd, "$BENCH_SKIPS")"
fi
if [ "${CI:-}" = true ] && [ -n "$skipped" ]; then
  echo "bench smoke: in CI every reference side but Keras must run (.ci/setup makes their venv)" >&2
  exit 1
fi
echo "bench smoke: every script ran"
