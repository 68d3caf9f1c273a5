#!/usr/bin/env bash
# Parity and speed of `falltool train-localizer` against scikit-learn on the calib2021
# fingerprints (4104 rows, 6 anchors, 4 sessions), same split, same preprocessing.
# usage: bench/localizer/run.sh [FALLTOOL] [THREADS]   (needs: pip install scikit-learn)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
bin=${1:-${CARGO_TARGET_DIR:-$root/target}/release/falltool}
threads=${2:-2}
data=$root/../shared/data/rssi/calib2021/calibration/calibration_df.csv
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "falltool: $bin ($threads threads); data: $data"
/usr/bin/time -f "falltool wall %e s, peak RSS %M KB" "$bin" -q train-localizer --fingerprint "$data" \
  --x-col x --y-col y --rssi-cols 'rssi_*' --time-col ts --time-unit ns --group-gap 60 \
  --threads "$threads" --out "$work/ours"
for fs in raw with-new-features; do
  for proto in holdout leave-one-session-out; do
    OMP_NUM_THREADS=$threads python3 "$here/sklearn_parity.py" "$data" "$work/ours/split.csv" \
      --features "$fs" --protocol "$proto" >> "$work/sk.jsonl"
  done
done
python3 - "$work/ours/results.json" "$work/ours/manifest.json" "$work/sk.jsonl" <<'PY'
import json, sys
res = json.load(open(sys.argv[1]))["results"]
tim = json.load(open(sys.argv[2]))["details"]["timings"]
sk = [json.loads(l) for l in open(sys.argv[3])]
ours = {(r["model"], r["feature_set"], r["protocol"]): r["mean_distance_error"] for r in res}
secs = {(t["model"], t["feature_set"], t["protocol"]): t["fit_seconds"] + t["predict_seconds"] for t in tim}
print(f"{'protocol':<22} {'features':<18} {'model':<18} {'MDE ours':>9} {'MDE sk':>9} {'diff %':>7} {'s ours':>8} {'s sk':>8} {'speed-up':>8}")
for s in sk:
    k = (s["model"], s["features"], s["protocol"])
    o, t = ours[k], secs[k]
    print(f"{k[2]:<22} {k[1]:<18} {k[0]:<18} {o:9.4f} {s['mde']:9.4f} {100*(o-s['mde'])/s['mde']:+7.1f} {t:8.2f} {s['fit_predict_seconds']:8.2f} {s['fit_predict_seconds']/t:8.1f}")
PY
