#!/usr/bin/env bash
# pipeline-run on trial recordings (issue 24): how many seconds of trial it processes per
# second of wall time, with the real detector, localizer and vision, on the four sample
# scenarios recorded as bags (pipeline-run --record), and how fast the vision stage judges a
# frame against the recording's camera rate (2 frames per second).
#
# usage: bench/pipeline/run.sh [--smoke] [REPEATS]   (default 5 repeats; --smoke: 1)
#   Needs the YOLOv8 fall model (../shared/scripts/get-fall-model.sh) and ../shared.
#
# 1. Records the scenarios once (mcap; the time of that run is reported too).
# 2. Replays the recordings REPEATS times, --no-passthrough and with the run recording, and
#    reports the median wall time, trial seconds / wall second overall, and the detector,
#    localizer and vision latencies from timing.json.
# 3. The IMU + RSSI path alone: the same replay with the vision stage left no frames
#    (--arrival-watch-s 0 and a camera topic the bags lack), so its wall time is that path's.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
repeats=${1:-5}
[ "$bench_smoke" = 1 ] && repeats=1
root=$bench_repo
shared=$root/../shared
model=$("$shared/scripts/get-fall-model.sh")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "falltool: $bench_bin; $(date -u +%FT%TZ); load: $(cut -d' ' -f1-3 /proc/loadavg)"
"$bench_bin" -q train-localizer --fingerprint "$root/sample-data/calib2021/calibration_df.csv" \
  --x-col x --y-col y --rssi-cols 'rssi_*' --models random-forest --out "$work/loc" >/dev/null
models=(--detector "$root/sample-data/pipeline/detector" --localizer "$work/loc" --vision-model "$model")
start=$(date +%s.%N)
"$bench_bin" -q pipeline-run --scenario "$root/sample-data/pipeline/scenarios" --shared "$shared" \
  "${models[@]}" --record mcap --out "$work/folder" >/dev/null
echo "folder replay + recording (4 scenarios): $(echo "$(date +%s.%N) - $start" | bc) s"
replay() {
  local out=$1; shift
  local start
  start=$(date +%s.%N)
  "$bench_bin" -q pipeline-run --bag "$work/folder/recordings/mcap" "${models[@]}" --out "$out" "$@" >/dev/null
  echo "$(date +%s.%N) - $start" | bc
}
for k in $(seq "$repeats"); do
  replay "$work/bag-$k" --no-passthrough >>"$work/no-pass.txt"
  replay "$work/pass-$k" >>"$work/pass.txt"
  replay "$work/imu-$k" --no-passthrough --camera-topic /none --arrival-watch-s 0 >>"$work/imu.txt"
done
python3 - "$work" <<'PY'
import json, statistics, sys
from pathlib import Path
w = Path(sys.argv[1])
trial_s = sum(s["duration_s"] for s in json.load(open(w / "bag-1/summary.json"))["scenarios"])
for name, what in [("no-pass", "replay, --no-passthrough"), ("pass", "replay + run recording"),
                   ("imu", "IMU + RSSI path (no frames)")]:
    times = [float(t) for t in (w / f"{name}.txt").read_text().split()]
    med = statistics.median(times)
    print(f"{what}: median {med:.2f} s of {len(times)} for {trial_s:.1f} s of trial: "
          f"{trial_s / med:.0f}x real time")
stages = json.load(open(w / "bag-1/timing.json"))["stages"]
for stage, s in stages.items():
    print(f"  {stage}: {s}")
PY
