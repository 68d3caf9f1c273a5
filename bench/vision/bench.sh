#!/usr/bin/env bash
# Per-image latency (pre-processing + inference + post-processing) of one ONNX detector:
# falltool eval-vision with ONNX Runtime and with tract, against Python onnxruntime with
# Ultralytics-style pre/post-processing, on the same images, in one run.
# Usage: bench/vision/bench.sh [RUNS] [THREADS]      (defaults 10, 2)
# Needs: a release build (cargo build --release), pip install onnxruntime==1.32.0
# opencv-python-headless numpy, and ../shared (the fall model via get-fall-model.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-10}
threads=${2:-2}
bin=${FALLTOOL:-${CARGO_TARGET_DIR:-/var/tmp/falltool-target}/release/falltool}
model=$(../shared/scripts/get-fall-model.sh)
images=(../shared/data/images/fp1.png ../shared/data/images/fp2.png ../shared/data/models/fastestdet/3.jpg)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/ds/images/test"
cp "${images[@]}" "$work/ds/images/test/"
printf 'path: .\ntest: images/test\nnames:\n  0: fallen\n  1: not_fallen\n' >"$work/ds/data.yaml"
ORT_DYLIB_PATH=${ORT_DYLIB_PATH:-$(python3 -c 'import os,glob,onnxruntime as o; print(sorted(glob.glob(os.path.join(os.path.dirname(o.__file__),"capi","libonnxruntime.so*")))[-1])')}
export ORT_DYLIB_PATH
echo "model $model; ${#images[@]} images x $runs runs; $threads intra-op threads; $(nproc) cores"
for be in ort tract; do
  r=$runs; [ "$be" = tract ] && r=$(( runs < 3 ? runs : 3 ))
  "$bin" eval-vision -q --json --model "$model" --class-map 'Fall=fallen,Normal=not_fallen' \
    --data "$work/ds/data.yaml" --out "$work/out-$be" --backend "$be" --runs "$r" --threads "$threads" \
    --conf 0.25 --ap-conf 0.25 >"$work/$be.json"
  python3 - "$work/$be.json" "$be" "$r" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))["models"][0]["timing"]
print(f"falltool {sys.argv[2]:<6} runs {sys.argv[3]:>2}: pre {t['preprocess_s']*1e3:7.2f} ms  inf {t['inference_s']*1e3:8.2f} ms  post {t['postprocess_s']*1e3:6.2f} ms  total {t['total_per_image_s']*1e3:8.2f} ms  (load {t['load_s']*1e3:.0f} ms)")
PY
done
python3 bench/vision/reference_onnxruntime.py "$model" "$runs" "$threads" "${images[@]}" >"$work/py.json"
python3 - "$work/py.json" "$runs" "$work/out-ort/human-fall-detection-yolov8/detections.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); t = r["timing"]
print(f"python onnxruntime {r['onnxruntime']} runs {sys.argv[2]:>2}: pre {t['preprocess_s']*1e3:7.2f} ms  inf {t['inference_s']*1e3:8.2f} ms  post {t['postprocess_s']*1e3:6.2f} ms  total {t['total_per_image_s']*1e3:8.2f} ms  (load {t['load_s']*1e3:.0f} ms)")
ours = json.load(open(sys.argv[3]))
print(f"detections at conf 0.25: python {len(r['detections'])}, falltool (ort) {len(ours)}")
PY
