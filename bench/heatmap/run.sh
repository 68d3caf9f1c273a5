#!/usr/bin/env bash
# heatmap benchmark: falltool heatmap (6 PNGs + blocks.csv) vs the pandas block-mean reference
# (scripts/heatmap_reference.py: block means only, no drawing) on calib2021's 4104-row
# calibration_df.csv over sample-data/calib2021-map, on this machine, in one run.
# FALLTOOL=path/to/falltool overrides the release binary. The data is small already, so
# --smoke runs the same thing; the Python side is skipped where the reference venv lacks pandas.
set -euo pipefail
source "$(dirname "$0")/../lib.sh"
bench_parse_smoke "$@"
here=$bench_repo
bin=$bench_bin
table=$here/../shared/data/rssi/calib2021/calibration/calibration_df.csv
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "falltool heatmap ($bin):"
/usr/bin/time -f "  wall %e s, peak RSS %M KiB" "$bin" -q heatmap --fingerprint "$table" \
    --x-col x --y-col y --rssi-cols 'rssi_*' --map "$here/sample-data/calib2021-map/map.yaml" \
    --anchor-positions "$here/../shared/data/rssi/calib2021/anchors.csv" --out "$out/hm" >/dev/null
bench_has_python "heatmap reference (pandas)" "$FALLTOOL_BENCH_PYTHON" pandas yaml || exit 0
echo "python pandas block means (scripts/heatmap_reference.py):"
/usr/bin/time -f "  wall %e s, peak RSS %M KiB" "$FALLTOOL_BENCH_PYTHON" "$here/scripts/heatmap_reference.py" >/dev/null
