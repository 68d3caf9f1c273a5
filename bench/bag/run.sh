#!/usr/bin/env bash
# bag benchmarks: decoding the nav2 bag (messages/s), writing rosbag2 bags (messages/s, WRITE
# Imu messages, default 200,000) and DTW at 4000x4000, full and banded, falltool vs the Python
# references, on this machine in one run.
#   bash bench/bag/run.sh [--smoke]   (from anywhere; ../shared beside the repository)
# The Python side (reference.py: rosbags 0.10.11, mcap 1.6.0, dtaidistance 2.5.1, in the venv
# .ci/setup makes) is reported as skipped where FALLTOOL_BENCH_PYTHON lacks them.
# --smoke: one pass over the bags, 2,000 messages written, DTW at 300x300, the harness built
# without optimisation.
set -euo pipefail
cd "$(dirname "$0")/../.."
BENCH_NO_FALLTOOL=1 source bench/lib.sh  # measures the harness, not the falltool binary
bench_parse_smoke "$@"
SHARED=../shared/data/ros2bags
TARGET=${BENCH_TARGET_DIR:-${CARGO_TARGET_DIR:-/var/tmp/falltool-target}/bench-bag}
REPEAT=${REPEAT:-5} N=4000 PROFILE=release
[ "$bench_smoke" = 1 ] && REPEAT=1 N=300 PROFILE=dev
# The harness compiles falltool's src/bag, src/align and src/formats/fingerprint.rs (by path),
# without the rest of falltool's dependency tree.
(cd bench/bag/harness && CARGO_TARGET_DIR=$TARGET cargo build --locked --profile "$PROFILE" --quiet)
H=$TARGET/$([ "$PROFILE" = dev ] && echo debug || echo release)/falltool-bag-bench
PY=$FALLTOOL_BENCH_PYTHON
python=0
bench_has_python "bag reference (rosbags, mcap, dtaidistance)" "$PY" rosbags mcap dtaidistance && python=1
echo "== decode nav2_turtlebot (8197 messages) x $REPEAT"
$H decode $SHARED/nav2_turtlebot/nav2_turtlebot.mcap $REPEAT
[ $python = 1 ] && "$PY" bench/bag/reference.py decode-mcap $SHARED/nav2_turtlebot/nav2_turtlebot.mcap $REPEAT
$H decode $SHARED/nav2_turtlebot_sqlite3 $REPEAT
[ $python = 1 ] && "$PY" bench/bag/reference.py decode-sqlite3 $SHARED/nav2_turtlebot_sqlite3 $REPEAT
WRITE=${WRITE:-200000}
[ "$bench_smoke" = 1 ] && WRITE=2000
out=$(mktemp -d)
times=$out/time.txt
trap 'rm -rf "$out"' EXIT
echo "== write $WRITE sensor_msgs/Imu messages (CDR encoding included), zstd chunks / one sqlite3 transaction"
for storage in mcap sqlite3; do
  $H write $WRITE $storage "$out/falltool-$storage"
  [ $python = 1 ] && "$PY" bench/bag/reference.py write $WRITE $storage "$out/rosbags-$storage"
done
echo "== DTW $N x $N (time; peak RSS from /usr/bin/time -v)"
for w in full 100; do
  for mode in distance path; do
    for tool in falltool dtaidistance; do
      if [ $tool = falltool ]; then cmd=("$H" dtw $N $w $mode); else
        [ $python = 1 ] || continue
        cmd=("$PY" bench/bag/reference.py dtw $N $w $mode)
      fi
      /usr/bin/time -v "${cmd[@]}" 2>"$times" | grep '^{'
      grep "Maximum resident" "$times" | sed "s/^\s*/   $tool $w $mode: /"
    done
  done
done
