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
# the wire. A third mode, native-train-only, runs the native round without the federated
# evaluation (fraction-evaluate 0), which is what fl-sim's in-process round does; the native
# modes also report where a message's time went (in the app, or pulling and pushing).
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

modes=(python native native-train-only)
for mode in "${modes[@]}"; do
    args=(--prep "$prep" --out "$work/$mode" --rounds 1 --falltool "$falltool" --no-classifier --timeout 3000)
    [ -n "$subjects" ] && args+=(--subjects "$subjects")
    [ "$mode" != python ] && args+=(--native all)
    [ "$mode" = native-train-only ] && args+=(--run-config "fraction-evaluate=0.0")
    "$here/flower/loopback.sh" "${args[@]}" 2>"$work/$mode.log" &
    script=$!
    peak=0 largest=0
    while kill -0 "$script" 2>/dev/null; do
        read -r rss one < <(ps -eo rss=,args= | awk '$2 != "timeout" && /flower-supernode|clientapp| fl-train-local | fl-client / && !/awk/ {s += $1; if ($1 > m) m = $1} END {print s + 0, m + 0}')
        [ "$rss" -gt "$peak" ] && peak=$rss
        [ "$one" -gt "$largest" ] && largest=$one
        sleep 0.2
    done
    wait "$script"
    echo "$peak $largest" >"$work/$mode.peak-kb"
done

"$venv/bin/python" - "$work" "${modes[@]}" <<'PY'
import glob, json, statistics, sys
work, modes = sys.argv[1], sys.argv[2:]
for mode in modes:
    history = json.load(open(f"{work}/{mode}/flower/history.json"))
    ls = json.load(open(f"{work}/{mode}/logs/flwr-ls.json"))["runs"][0]
    traffic = ls["network-traffic"]
    clients = len(history[0]["train"]["clients"])
    peak, largest = map(int, open(f"{work}/{mode}.peak-kb").read().split())
    print(f"{mode}: {clients} nodes; round {history[0]['seconds']:.2f} s (train + evaluate); "
          f"edge peak RSS {peak / 1024:.0f} MiB ({peak / 1024 / clients:.0f} MiB per node; "
          f"largest one process {largest / 1024:.0f} MiB); "
          f"SuperLink traffic in {traffic['inbound-bytes']} B, out {traffic['outbound-bytes']} B")
    if mode != "python":
        sent = received = 0
        by_type = {}
        for f in glob.glob(f"{work}/{mode}/native/*/messages.json"):
            for m in json.load(open(f)):
                sent += m["bytes_pushed"]
                received += m["bytes_pulled"]
                by_type.setdefault(m["message_type"], []).append(m)
        print(f"{mode}: message objects pulled {received} B, pushed {sent} B over all nodes")
        for kind, ms in sorted(by_type.items()):
            end_to_end = statistics.mean(m["seconds"] for m in ms)
            app = statistics.mean(m["app_seconds"] for m in ms)
            receive = statistics.mean(m.get("receive_seconds", 0.0) for m in ms)
            print(f"{mode}: {len(ms)} {kind} messages, {end_to_end:.2f} s each from pulled to "
                  f"reply pushed: {receive:.2f} s receiving, {app:.2f} s in the app, "
                  f"{end_to_end - receive - app:.2f} s replying")
PY
