# The worked pipeline: each target runs one falltool subcommand on the previous one's files.
# Run from the repository root with: make -C sample-data demo
FALLTOOL ?= cargo run --quiet --locked --
OUT ?= out

.PHONY: demo clean
demo: $(OUT)/reliability/report.json

$(OUT)/reliability/report.json:
	cd .. && $(FALLTOOL) combine-reliability --paper --out sample-data/$(OUT)/reliability --force

clean:
	rm -rf $(OUT)
