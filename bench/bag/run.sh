#!/usr/bin/env bash
# bag-to-fingerprint benchmarks: decoding the nav2 bag (messages/s) and DTW at 4000x4000, full and
# banded, falltool vs the Python references, on this machine in one run.
#   pip install rosbags==0.10.11 mcap==1.3.1 dtaidistance==2.5.1
#   bash bench/bag/run.sh            (from the repository root; ../shared beside it)
set -euo pipefail
cd "$(dirname "$0")/../.."
SHARED=../shared/data/ros2bags
TARGET=${BENCH_TARGET_DIR:-/var/tmp/falltool-bench-target}
# The harness compiles falltool's src/bag and src/align (by path) in release, without the rest
# of falltool's dependency tree.
(cd bench/bag/harness && CARGO_TARGET_DIR=$TARGET cargo build --release --quiet)
H=$TARGET/release/falltool-bag-bench
REPEAT=${REPEAT:-5}
echo "== decode nav2_turtlebot (8197 messages) x $REPEAT"
$H decode $SHARED/nav2_turtlebot/nav2_turtlebot.mcap $REPEAT
python3 bench/bag/reference.py decode-mcap $SHARED/nav2_turtlebot/nav2_turtlebot.mcap $REPEAT
$H decode $SHARED/nav2_turtlebot_sqlite3 $REPEAT
python3 bench/bag/reference.py decode-sqlite3 $SHARED/nav2_turtlebot_sqlite3 $REPEAT
echo "== DTW 4000 x 4000 (time; peak RSS from /usr/bin/time -v)"
for w in full 100; do
  for mode in distance path; do
    for tool in falltool dtaidistance; do
      if [ $tool = falltool ]; then cmd=("$H" dtw 4000 $w $mode); else cmd=(python3 bench/bag/reference.py dtw 4000 $w $mode); fi
      /usr/bin/time -v "${cmd[@]}" 2>/tmp/bench-bag-time.txt | grep '^{'
      grep "Maximum resident" /tmp/bench-bag-time.txt | sed "s/^\s*/   $tool $w $mode: /"
    done
  done
done
