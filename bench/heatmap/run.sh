#!/usr/bin/env bash
# heatmap benchmark: falltool heatmap (6 PNGs + blocks.csv) vs the pandas block-mean reference
# (scripts/heatmap_reference.py: block means only, no drawing) on calib2021's 4104-row
# calibration_df.csv over sample-data/calib2021-map, on this machine, in one run.
# FALLTOOL=path/to/falltool overrides the release binary.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin=${FALLTOOL:-${CARGO_TARGET_DIR:-$here/target}/release/falltool}
table=$here/../shared/data/rssi/calib2021/calibration/calibration_df.csv
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "falltool heatmap ($bin):"
/usr/bin/time -f "  wall %e s, peak RSS %M KiB" "$bin" -q heatmap --fingerprint "$table" \
    --x-col x --y-col y --rssi-cols 'rssi_*' --map "$here/sample-data/calib2021-map/map.yaml" \
    --anchor-positions "$here/../shared/data/rssi/calib2021/anchors.csv" --out "$out/hm" >/dev/null
echo "python pandas block means (scripts/heatmap_reference.py):"
/usr/bin/time -f "  wall %e s, peak RSS %M KiB" python3 "$here/scripts/heatmap_reference.py" >/dev/null
