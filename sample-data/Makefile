# The worked pipeline on sample-data/: each target runs one falltool subcommand on the files the
# previous one wrote, so `make` rebuilds only what changed. Run: make -C sample-data demo
#
#   ble-bag/calib4_mcap ──bag-to-fingerprint──▶ fingerprint.csv ──train-localizer──▶ bag-localizer/
#   calib2021/calibration_df.csv + calib2021-map/map.yaml ──heatmap──▶ heatmap/*.png
#   calib2021/calibration_df.csv ──train-localizer──▶ localizer/ (results.csv, error CDF, model/)
#   the paper's stage rates ──combine-reliability──▶ reliability/report.json
#
# The bag was made from calib2021's per-session table (calib4_df.csv), whose positions are in
# that session's own SLAM frame; the map is registered to the merged table's frame
# (calibration_df.csv). So the heatmap is drawn from the merged table, not from the bag.
FALLTOOL ?= cargo run --quiet --locked --
OUT ?= out
# Paths are given relative to the repository root, where FALLTOOL runs.
S := sample-data

.PHONY: demo clean
demo: $(OUT)/bag-localizer/manifest.json $(OUT)/heatmap/manifest.json \
      $(OUT)/localizer/manifest.json $(OUT)/reliability/report.json
	@echo "demo outputs in sample-data/$(OUT)/"

$(OUT)/fingerprint.csv: ble-bag/calib4_mcap/*
	mkdir -p $(OUT)
	cd .. && $(FALLTOOL) bag-to-fingerprint --bag $(S)/ble-bag/calib4_mcap --out $(S)/$@ --force \
	    --rssi-topic /ble_scan --rssi-id-field 'readings[].anchor_id' --rssi-value-field 'readings[].rssi'

$(OUT)/bag-localizer/manifest.json: $(OUT)/fingerprint.csv
	cd .. && $(FALLTOOL) train-localizer --fingerprint $(S)/$(OUT)/fingerprint.csv \
	    --models random-forest,decision-tree --out $(S)/$(OUT)/bag-localizer --force

$(OUT)/heatmap/manifest.json: calib2021/calibration_df.csv calib2021-map/map.yaml
	cd .. && $(FALLTOOL) heatmap --fingerprint $(S)/calib2021/calibration_df.csv \
	    --x-col x --y-col y --rssi-cols 'rssi_*' --anchor-positions $(S)/calib2021/anchors.csv \
	    --map $(S)/calib2021-map/map.yaml --out $(S)/$(OUT)/heatmap --force

$(OUT)/localizer/manifest.json: calib2021/calibration_df.csv
	cd .. && $(FALLTOOL) train-localizer --fingerprint $(S)/calib2021/calibration_df.csv \
	    --x-col x --y-col y --rssi-cols 'rssi_*' \
	    --models random-forest,decision-tree,gradient-boosting --out $(S)/$(OUT)/localizer --force

$(OUT)/reliability/report.json:
	cd .. && $(FALLTOOL) combine-reliability --paper --out $(S)/$(OUT)/reliability --force

clean:
	rm -rf $(OUT)
