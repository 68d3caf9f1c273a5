#!/usr/bin/env bash
# Per-image latency (pre-processing + inference + post-processing) of one ONNX detector:
# falltool eval-vision with ONNX Runtime and with tract, against Python onnxruntime with
# Ultralytics-style pre/post-processing, on the same images, in one run.
# Usage: bench/vision/bench.sh [--smoke] [RUNS] [THREADS]      (defaults 10, 2)
# Needs: a release build (cargo build --release), ONNX Runtime 1.32.0 (the venv .ci/setup makes,
# or ORT_DYLIB_PATH), and ../shared (the fall model via get-fall-model.sh). The Python side
# needs onnxruntime, opencv-python-headless and numpy in FALLTOOL_BENCH_PYTHON and is skipped
# by name without them. --smoke: one image, one run.
set -euo pipefail
cd "$(dirname "$0")/../.."
source bench/lib.sh
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
runs=${1:-10}
threads=${2:-2}
bin=$bench_bin
model=$(../shared/scripts/get-fall-model.sh)
images=(../shared/data/images/fp1.png ../shared/data/images/fp2.png ../shared/data/models/fastestdet/3.jpg)
[ "$bench_smoke" = 1 ] && runs=1 images=(../shared/data/images/fp1.png)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/ds/images/test"
cp "${images[@]}" "$work/ds/images/test/"
printf 'path: .\ntest: images/test\nnames:\n  0: fallen\n  1: not_fallen\n' >"$work/ds/data.yaml"
ort_venv=${FALLTOOL_ORT_VENV:-${XDG_DATA_HOME:-$HOME/.local/share}/falltool/onnxruntime}
ORT_DYLIB_PATH=${ORT_DYLIB_PATH:-$(ls "$ort_venv"/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so* | sort | tail -1)}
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
bench_has_python "vision reference (onnxruntime, opencv)" "$FALLTOOL_BENCH_PYTHON" onnxruntime cv2 numpy || exit 0
"$FALLTOOL_BENCH_PYTHON" bench/vision/reference_onnxruntime.py "$model" "$runs" "$threads" "${images[@]}" >"$work/py.json"
python3 - "$work/py.json" "$runs" "$work/out-ort/human-fall-detection-yolov8/detections.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); t = r["timing"]
print(f"python onnxruntime {r['onnxruntime']} runs {sys.argv[2]:>2}: pre {t['preprocess_s']*1e3:7.2f} ms  inf {t['inference_s']*1e3:8.2f} ms  post {t['postprocess_s']*1e3:6.2f} ms  total {t['total_per_image_s']*1e3:8.2f} ms  (load {t['load_s']*1e3:.0f} ms)")
ours = json.load(open(sys.argv[3]))
print(f"detections at conf 0.25: python {len(r['detections'])}, falltool (ort) {len(ours)}")
PY
