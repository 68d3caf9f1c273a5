#!/usr/bin/env bash
# fl-sim training throughput against the authors' stack (Keras on tensorflow-cpu), same
# architecture, same machine, one run.
#
#   bench/fl/run.sh [--smoke] [KERAS_PYTHON]
#
# KERAS_PYTHON: an interpreter with tensorflow-cpu (default FALLTOOL_KERAS_PYTHON, else the
# reference venv's); without tensorflow the Keras side is reported as skipped. The synthetic
# data is made with the reference venv's numpy and pyarrow. Prints windows/s for forward +
# backward + Adam on the autoencoder (batch 256, 40×6 windows): Keras with 1 and 2 threads; falltool
# cl (one model) with 1 and 2 threads; falltool fl (8 clients, trained two at a time) with 2
# threads. WINDOWS (4096) and EPOCHS (2 timed, after a warm-up) size it; --smoke: 256 and 1.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
keras_py="${1:-${FALLTOOL_KERAS_PYTHON:-$FALLTOOL_BENCH_PYTHON}}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
windows=${WINDOWS:-4096}
epochs=${EPOCHS:-2}
[ "$bench_smoke" = 1 ] && windows=256 epochs=1

bench_has_python "fl synthetic data (make_data.py)" "$FALLTOOL_BENCH_PYTHON" numpy pyarrow || exit 0
"$FALLTOOL_BENCH_PYTHON" "$here/make_data.py" "$work/prep" "$windows"
echo "== Keras $(date -u +%FT%TZ), $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
if bench_has_python keras "$keras_py" tensorflow; then
  for threads in 1 2; do
    "$keras_py" "$here/keras_throughput.py" --threads "$threads" --windows "$windows" --epochs "$epochs"
  done
fi

ours() {
  local label="$1"; shift
  # --l2 0.01: the same loss as the Keras model below, which declares and (by fit) applies it.
  "$bench_bin" fl-sim --quiet --data "$work/prep" --out "$work/out-$label" --classifier-epochs 0 --l2 0.01 "$@" >/dev/null
  python3 - "$work/out-$label" "$label" <<'PY'
import json, sys
out, label = sys.argv[1], sys.argv[2]
timing = json.load(open(f"{out}/timing.json"))
windows = json.load(open(f"{out}/metrics.json"))["windows"]
secs = timing["round_seconds"][1:]  # the first round/epoch is warm-up
train = windows["d_train_adl"]
print(json.dumps({"falltool": label, "threads": timing["threads"], "windows": train,
                  "epochs": len(secs), "seconds": sum(secs), "windows_per_s": train * len(secs) / sum(secs)}))
PY
}
echo "== falltool $("$bench_bin" --version)"
ours cl-1thread --mode cl --epochs $((epochs + 1)) --threads 1
ours cl-2threads --mode cl --epochs $((epochs + 1)) --threads 2
ours fl-2threads --mode fl --rounds $((epochs + 1)) --threads 2
