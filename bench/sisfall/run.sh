#!/usr/bin/env bash
# Benchmark: `falltool sisfall-prep --preset paper` against the pandas/NumPy script doing the
# same processing, on the full SisFall dataset, on this machine, in one run. Prints wall time
# and peak memory (GNU time -v) of each, then checks that the outputs agree.
#
# Usage: bench/sisfall/run.sh [--smoke] [SISFALL_ROOT]   (default: unpacks to /var/tmp/falltool-data)
#        FALLTOOL=/path/to/falltool bench/sisfall/run.sh ...   (another binary than the release one)
# Needs: the release binary (cargo build --release); the pandas side needs numpy, pandas and
# pyarrow in FALLTOOL_BENCH_PYTHON (the venv .ci/setup makes) and is skipped by name without.
# --smoke: SisFall's two-subject subset in ../shared, outputs in a temporary folder.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
repo=$bench_repo
bin=$bench_bin
if [ "$bench_smoke" = 1 ]; then
  root=$repo/../shared/data/sisfall/subset
  out=$(mktemp -d)
  trap 'rm -rf "$out"' EXIT
else
  root=${1:-$("$repo/../shared/scripts/unpack-sisfall.sh")}
  out=$repo/bench/out/sisfall
  mkdir -p "$out"
fi

measure() { # name, command...
  local name=$1; shift
  local log="$out/$(echo "$name" | tr -c 'a-zA-Z0-9\n' '_').time"
  /usr/bin/time -v "$@" 2> "$log" >/dev/null || { cat "$log" >&2; exit 1; }
  local wall mem cpu
  wall=$(grep 'Elapsed (wall clock)' "$log" | awk '{print $NF}')
  mem=$(grep 'Maximum resident set size' "$log" | awk '{print $NF}')
  # CPU time (user + system): less sensitive than wall time to other jobs on a shared machine.
  cpu=$(awk -F': ' '/User time|System time/ {s += $2} END {printf "%.2f", s}' "$log")
  printf '%-34s wall %10s   cpu %7s s   peak RSS %8.1f MiB\n' "$name" "$wall" "$cpu" \
    "$(echo "$mem / 1024" | bc -l)"
}

echo "data: $root ($(find "$root" -name '*_R*.txt' | wc -l) trial files); machine: $(nproc) cores," \
  "load average $(cut -d' ' -f1-3 /proc/loadavg)"
# Warm the page cache so that both read from memory.
cat "$root"/*/*.txt > /dev/null
measure "falltool (2 threads)" env RAYON_NUM_THREADS=2 "$bin" -q sisfall-prep --preset paper \
  --input "$root" --out "$out/falltool" --force
measure "falltool (1 thread)" env RAYON_NUM_THREADS=1 "$bin" -q sisfall-prep --preset paper \
  --input "$root" --out "$out/falltool-1" --force
bench_has_python "sisfall-prep reference (pandas)" "$FALLTOOL_BENCH_PYTHON" numpy pandas pyarrow || exit 0
rm -rf "$out/python"
measure "python pandas/numpy (1 process)" "$FALLTOOL_BENCH_PYTHON" "$here/prep_paper.py" "$root" "$out/python" \
  --splits-from "$out/falltool/manifest.json"
"$FALLTOOL_BENCH_PYTHON" "$here/compare.py" "$out/falltool" "$out/python"
