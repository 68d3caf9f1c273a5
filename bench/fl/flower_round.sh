#!/usr/bin/env bash
# One Flower round with falltool clients against fl-sim's in-process round, on the same
# sisfall-prep folder, the same machine, in one run (BENCHMARKS.md "Federated training on
# Flower").
#   bench/fl/flower_round.sh PREP WORK [ROUNDS]
#   bench/fl/flower_round.sh --smoke WORK        (SisFall's two-subject subset, 1 round, one client)
# PREP: sisfall-prep output; WORK: a scratch folder (replaced). Needs a release build
# (FALLTOOL, default target/release/falltool) and flwr 1.42.0 in FALLTOOL_FLWR_VENV (without it
# the Flower side is reported as skipped).
set -euo pipefail
source "$(dirname "$0")/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
here=$bench_repo
falltool=$bench_bin
venv=${FALLTOOL_FLWR_VENV:-/var/tmp/venv-flwr}
subjects=()
if [ "$bench_smoke" = 1 ]; then
  work=$1 rounds=1
  rm -rf "$work" && mkdir -p "$work"
  prep=$work/prep
  "$falltool" sisfall-prep --quiet --input "$here/../shared/data/sisfall/subset" --out "$prep" >/dev/null
  # The subset's one D_train subject is the one client.
else
  prep=$1 work=$2 rounds=${3:-2}
  rm -rf "$work" && mkdir -p "$work"
fi
[ -x "$venv/bin/flwr" ] || { echo "skipped: flower round (no flwr in $venv)"; [ -n "${BENCH_SKIPS:-}" ] && echo "flower round" >>"$BENCH_SKIPS"; exit 0; }

# fl-sim: the same rounds in one process (2 threads, one client per thread at a time).
/usr/bin/time -f "%e %M" -o "$work/fl-sim.time" "$falltool" fl-sim --quiet --data "$prep" \
    --out "$work/sim" --rounds "$rounds" --classifier-epochs 0 >/dev/null

# One client's step alone (the first D_train client), from round 0's weights.
"$falltool" fl-train-local --quiet --data "$prep" --init --npy --out "$work/init" >/dev/null
client=$("$venv/bin/python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["clients"][0]["subject"])' "$work/sim/metrics.json")
/usr/bin/time -f "%e %M" -o "$work/client.time" "$falltool" fl-train-local --quiet --data "$prep" \
    --subject "$client" --global "$work/init/arrays" --round 1 --npy --out "$work/client" >/dev/null

# The Flower federation: a SuperLink and one SuperNode per client on loopback.
"$here/flower/loopback.sh" --prep "$prep" --out "$work/fed" --rounds "$rounds" "${subjects[@]}" \
    --falltool "$falltool" --no-classifier --timeout 3000 &
script=$!
peak=0
while kill -0 "$script" 2>/dev/null; do
    # Resident memory of every Flower and falltool process, summed (kB).
    rss=$(ps -eo rss=,args= | awk '/flower-|flwr-|falltool fl-train-local/ && !/awk/ {s += $1} END {print s + 0}')
    [ "$rss" -gt "$peak" ] && peak=$rss
    sleep 0.5
done
wait "$script"

"$venv/bin/python" - "$work" "$peak" <<'PY'
import json, os, sys
work, peak = sys.argv[1], int(sys.argv[2])
sim = json.load(open(f"{work}/sim/timing.json"))
history = json.load(open(f"{work}/fed/flower/history.json"))
sim_s, sim_rss = open(f"{work}/fl-sim.time").read().split()
client_s, client_rss = open(f"{work}/client.time").read().split()
payload = sum(os.path.getsize(f"{work}/fed/flower/global/{f}") for f in os.listdir(f"{work}/fed/flower/global"))
clients = len(history[0]["train"]["clients"])
print(f"clients: {clients}")
print(f"fl-sim round seconds (in process, 2 threads): {[round(s, 2) for s in sim['round_seconds']]}; whole run {sim_s} s, peak RSS {int(sim_rss) // 1024} MiB")
print(f"Flower round seconds (train + evaluate, {clients} SuperNodes): {[round(e['seconds'], 2) for e in history]}")
print(f"one fl-train-local step alone: {client_s} s, peak RSS {int(client_rss) // 1024} MiB")
print(f"arrays per message (np.save bytes of the 11 tensors): {payload} B; per client per round: {payload} B down + {payload} B up for train, {payload} B down for evaluate")
print(f"peak RSS of all Flower + falltool processes during the run: {peak // 1024} MiB")
PY
