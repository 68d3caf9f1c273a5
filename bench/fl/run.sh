#!/usr/bin/env bash
# fl-sim training throughput against the authors' stack (Keras on tensorflow-cpu), same
# architecture, same machine, one run. Not run in CI.
#
#   bench/fl/run.sh [PYTHON]   (PYTHON: an interpreter with tensorflow-cpu, numpy, pyarrow)
#
# Prints windows/s for forward + backward + Adam on the autoencoder (batch 256, 40×6 windows):
# Keras with 2 threads; falltool cl (one model) with 1 and 2 threads; falltool fl (8 clients,
# trained two at a time) with 2 threads.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
py="${1:-python3}"
bin="${FALLTOOL:-${CARGO_TARGET_DIR:-$here/../../target}/release/falltool}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
windows=${WINDOWS:-4096}
epochs=${EPOCHS:-2}

"$py" "$here/make_data.py" "$work/prep" "$windows"
echo "== Keras $(date -u +%FT%TZ), $(nproc) cores"
"$py" "$here/keras_throughput.py" --threads 2 --windows "$windows" --epochs "$epochs"

ours() {
  local label="$1"; shift
  # --l2 0.01: the same loss as the Keras model below, which declares and (by fit) applies it.
  "$bin" fl-sim --quiet --data "$work/prep" --out "$work/out-$label" --classifier-epochs 0 --l2 0.01 "$@" >/dev/null
  python3 - "$work/out-$label/manifest.json" "$label" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["details"]
secs = m["round_seconds"][1:]  # the first round/epoch is warm-up
train = sum(v for k, v in m["windows"].items() if k == "d_train_adl")
print(json.dumps({"falltool": sys.argv[2], "threads": m["threads"], "windows": train,
                  "epochs": len(secs), "seconds": sum(secs), "windows_per_s": train * len(secs) / sum(secs)}))
PY
}
echo "== falltool $("$bin" --version)"
ours cl-1thread --mode cl --epochs $((epochs + 1)) --threads 1
ours cl-2threads --mode cl --epochs $((epochs + 1)) --threads 2
ours fl-2threads --mode fl --rounds $((epochs + 1)) --threads 2
