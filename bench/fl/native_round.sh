#!/usr/bin/env bash
# One Flower round with native `falltool fl-client` nodes against the same round with flwr's
# Python SuperNode (falltool ClientApp → fl-train-local), same prep, same SuperLink, same
# machine, in one run (BENCHMARKS.md "Native SuperNode").
#   bench/fl/native_round.sh PREP WORK [SUBJECTS]
#   bench/fl/native_round.sh --smoke WORK        (SisFall's two-subject subset, one node)
# PREP: sisfall-prep output; WORK: a scratch folder (replaced); SUBJECTS: the clients (default
# every D_train subject). Needs a release build (FALLTOOL, default target/release/falltool) and
# flwr 1.42.0 in FALLTOOL_FLWR_VENV. Reports per mode: the round's seconds (the ServerApp's
# history.json), the peak resident memory of the edge side (every SuperNode-side process:
# flower-supernode, its ClientApp processes and fl-train-local, or fl-client; summed, sampled
# every 0.2 s; the binary may have any name) and the SuperLink's own count of the run's bytes on
# the wire.
set -euo pipefail
source "$(dirname "$0")/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
here=$bench_repo
falltool=$bench_bin
venv=${FALLTOOL_FLWR_VENV:-/var/tmp/venv-flwr}
if [ "$bench_smoke" = 1 ]; then
  work=$1 subjects=""  # the subset's one D_train subject
  rm -rf "$work" && mkdir -p "$work"
  prep=$work/prep
  "$falltool" sisfall-prep --quiet --input "$here/../shared/data/sisfall/subset" --out "$prep" >/dev/null
else
  prep=$1 work=$2 subjects=${3:-}
  rm -rf "$work" && mkdir -p "$work"
fi
[ -x "$venv/bin/flwr" ] || { echo "skipped: native round (no flwr in $venv)"; [ -n "${BENCH_SKIPS:-}" ] && echo "native round" >>"$BENCH_SKIPS"; exit 0; }

for mode in python native; do
    args=(--prep "$prep" --out "$work/$mode" --rounds 1 --falltool "$falltool" --no-classifier --timeout 3000)
    [ -n "$subjects" ] && args+=(--subjects "$subjects")
    [ "$mode" = native ] && args+=(--native all)
    "$here/flower/loopback.sh" "${args[@]}" 2>"$work/$mode.log" &
    script=$!
    peak=0
    while kill -0 "$script" 2>/dev/null; do
        rss=$(ps -eo rss=,args= | awk '$2 != "timeout" && /flower-supernode|clientapp| fl-train-local | fl-client / && !/awk/ {s += $1} END {print s + 0}')
        [ "$rss" -gt "$peak" ] && peak=$rss
        sleep 0.2
    done
    wait "$script"
    echo "$peak" >"$work/$mode.peak-kb"
done

"$venv/bin/python" - "$work" <<'PY'
import glob, json, sys
work = sys.argv[1]
for mode in ("python", "native"):
    history = json.load(open(f"{work}/{mode}/flower/history.json"))
    ls = json.load(open(f"{work}/{mode}/logs/flwr-ls.json"))["runs"][0]
    traffic = ls["network-traffic"]
    clients = len(history[0]["train"]["clients"])
    peak = int(open(f"{work}/{mode}.peak-kb").read())
    print(f"{mode}: {clients} nodes; round {history[0]['seconds']:.2f} s (train + evaluate); "
          f"edge peak RSS {peak / 1024:.0f} MiB ({peak / 1024 / clients:.0f} MiB per node); "
          f"SuperLink traffic in {traffic['inbound-bytes']} B, out {traffic['outbound-bytes']} B")
    if mode == "native":
        sent = received = 0
        for f in glob.glob(f"{work}/native/native/*/messages.json"):
            for m in json.load(open(f)):
                sent += m["bytes_pushed"]
                received += m["bytes_pulled"]
        print(f"native: message objects pulled {received} B, pushed {sent} B over all nodes")
PY
