#!/usr/bin/env bash
# Runs falltool's federated autoencoder on a real Flower federation on this machine: a
# SuperLink and one SuperNode per client, all on 127.0.0.1, then the classifier step (fl-sim
# --autoencoder) on the federation's final weights. Every process it starts is stopped by PID
# when it ends, fails or is interrupted.
#
#   flower/loopback.sh --prep PREP --out OUT [--subjects "SA01 SE06"] [--rounds N]
#                      [--strategy fedavg] [--run-config 'key=value …'] [--falltool BIN]
#                      [--flwr-venv DIR] [--timeout SECONDS] [--initial-arrays DIR]
#                      [--seed N] [--state-file] [--no-classifier] [--force]
#                      [--native "SA01 …" | --native all]
#
# PREP is sisfall-prep's output; the clients default to its D_train subjects. The --native
# subjects join as `falltool fl-client`, the Rust SuperNode (no Python on that node); the others
# as flwr's Python SuperNode running the falltool ClientApp. OUT gets
#   OUT/init/        round 0's weights (falltool fl-train-local --init --npy), unless
#                    --initial-arrays names a folder of NAME.npy to start from (an earlier
#                    run's OUT/flower/global, to go on training)
#   OUT/flower/      the ServerApp's run: rounds/NNN/NAME.npy, global/, history.json, run.json
#   OUT/detector/    fl-sim's run on OUT/flower/global: metrics.json and the model/ folder that
#                    pipeline-run loads
#   OUT/native/SUBJECT/  a native node's messages.json and manifest (with --native)
#   OUT/logs/        superlink.log, supernode-SUBJECT.log, flwr-run.log, flwr-ls.json (and with --state-file
#                    the SuperLink's SQLite state: a SuperLink that dies during the run is then
#                    restarted on the same port and state)
# Exit status: 0 when the federation and the classifier finished, 2 otherwise.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
prep="" out="" subjects="" native="" initial="" state_file=0 rounds=3 strategy=fedavg extra_config="" falltool="" force=0
venv=${FALLTOOL_FLWR_VENV:-/var/tmp/venv-flwr} limit=3600 classifier=1 seed=42
die() { echo "loopback.sh: error: $*" >&2; exit 2; }
while [ $# -gt 0 ]; do
    case $1 in
        --prep) prep=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        --subjects) subjects=$2; shift 2 ;;
        --native) native=$2; shift 2 ;;
        --rounds) rounds=$2; shift 2 ;;
        --strategy) strategy=$2; shift 2 ;;
        --run-config) extra_config=$2; shift 2 ;;
        --falltool) falltool=$2; shift 2 ;;
        --flwr-venv) venv=$2; shift 2 ;;
        --timeout) limit=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --initial-arrays) initial=$(cd "$2" && pwd) || die "no folder $2"; shift 2 ;;
        --no-classifier) classifier=0; shift ;;
        --state-file) state_file=1; shift ;;
        --force) force=1; shift ;;
        -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
        *) die "unknown argument $1 (see --help)" ;;
    esac
done
[ -n "$prep" ] && [ -n "$out" ] || die "--prep and --out are required (see --help)"
[ -f "$prep/windows.parquet" ] || die "$prep is not a sisfall-prep output (no windows.parquet)"
[ -x "$venv/bin/flower-superlink" ] || die "no Flower in $venv (python3 -m venv $venv && $venv/bin/pip install flwr==1.42.0)"
if [ -z "$falltool" ]; then
    falltool=$(command -v falltool || true)
    [ -n "$falltool" ] || die "no falltool on PATH; pass --falltool BIN"
fi
prep=$(cd "$prep" && pwd)
falltool=$(cd "$(dirname "$falltool")" && pwd)/$(basename "$falltool")
if [ -e "$out" ]; then
    [ "$force" = 1 ] || die "$out exists (--force replaces it)"
    [ -f "$out/flower/run.json" ] || [ -d "$out/logs" ] || die "$out exists and is not a loopback.sh output; not replacing it"
    rm -rf "$out"
fi
mkdir -p "$out/logs"
out=$(cd "$out" && pwd)
if [ -z "$subjects" ]; then
    # The subjects with D_train trials (a window-level split marks every trial "mixed").
    subjects=$("$venv/bin/python" -c 'import csv,sys; print(" ".join(sorted({r["subject"] for r in csv.DictReader(open(sys.argv[1])) if r["split"] in ("d_train", "mixed")})))' "$prep/trials.csv")
fi
read -r -a clients <<<"$subjects"
[ ${#clients[@]} -gt 0 ] || die "no clients"
[ "$native" = all ] && native=$subjects
is_native() { case " $native " in *" $1 "*) return 0 ;; esac; return 1; }
for subject in $native; do
    case " $subjects " in *" $subject "*) ;; *) die "--native $subject is not one of the clients ($subjects)" ;; esac
done

# The SuperLink and SuperNodes start flower-superexec and the apps from the venv's bin.
export PATH="$venv/bin:$PATH" FLWR_TELEMETRY_ENABLED=0 FLWR_HOME
FLWR_HOME=$(mktemp -d "${TMPDIR:-/tmp}/falltool-flwr-home.XXXXXX")
pids=() ports=()
# Flower's own children (SuperExec, ServerApp, ClientApps) run in sessions of their own and can
# outlive a SuperLink or SuperNode that is killed: they are found by the ports they were given.
flower_children() {
    local proc port
    for proc in /proc/[0-9]*; do
        for port in "${ports[@]}"; do
            if { tr '\0' ' ' <"$proc/cmdline"; } 2>/dev/null | grep -q -- "127.0.0.1:$port\b"; then
                echo "${proc#/proc/}"
                break
            fi
        done
    done
}
stop_all() {
    local pid
    pids+=($(flower_children))
    for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -KILL "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$FLWR_HOME"
}
trap stop_all EXIT
trap 'exit 2' INT TERM

free_ports() {
    "$venv/bin/python" - "$1" <<'EOF'
import socket, sys
socks = [socket.socket() for _ in range(int(sys.argv[1]))]
for s in socks:
    s.bind(("127.0.0.1", 0))
print(" ".join(str(s.getsockname()[1]) for s in socks))
EOF
}
wait_for_port() {
    for _ in $(seq 150); do
        (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null && return 0
        kill -0 "$2" 2>/dev/null || die "$3 exited; see $4"
        sleep 0.2
    done
    die "$3 did not open 127.0.0.1:$1 in 30 s; see $4"
}
read -r -a ports <<<"$(free_ports $((${#clients[@]} + 1)))"
superlink_port=${ports[0]}

run_config="num-server-rounds=$rounds strategy=\"$strategy\" seed=$seed"
run_config+=" initial-arrays=\"${initial:-$out/init/arrays}\" out-dir=\"$out/flower\""
run_config+=" min-nodes=${#clients[@]} falltool=\"$falltool\" $extra_config"
# The round-0 weights for the run's seed and architecture.
"$venv/bin/python" - "$here/pyproject.toml" "$run_config" >"$out/logs/init-args" <<'EOF'
import sys, tomllib
from flwr.common.config import parse_config_args
cfg = tomllib.load(open(sys.argv[1], "rb"))["tool"]["flwr"]["app"]["config"]
cfg.update(parse_config_args([sys.argv[2]]))
for key in ("seed", "lstm-units", "latent-units", "l2"):
    print(f"--{key}\n{cfg[key]}")
EOF
mapfile -t init_args <"$out/logs/init-args"
if [ -z "$initial" ]; then
    "$falltool" fl-train-local --quiet --data "$prep" --init --npy "${init_args[@]}" \
        --out "$out/init" >/dev/null
fi

cat >"$FLWR_HOME/config.toml" <<EOF
[superlink]
default = "loopback"

[superlink.loopback]
address = "127.0.0.1:$superlink_port"
insecure = true
EOF

echo "loopback.sh: SuperLink on 127.0.0.1:$superlink_port, ${#clients[@]} SuperNodes: ${clients[*]}" >&2
# With --state-file the SuperLink keeps its state in SQLite, and one restarted on it finds its
# nodes again (an in-memory SuperLink restarts empty: its SuperNodes and ServerApp give up). It
# is off by default: with 23 SuperNodes pushing at once, SQLite answered "database is locked"
# and the replies were lost.
state=()
[ "$state_file" = 1 ] && state=(--database "$out/logs/superlink-state.db")
start_superlink() {
    timeout "$limit" "$venv/bin/flower-superlink" --insecure --host 127.0.0.1 \
        --port "$superlink_port" "${state[@]}" \
        --disable-runtime-dependency-installation >>"$out/logs/superlink.log" 2>&1 &
    superlink_pid=$!
    pids+=("$superlink_pid")
    wait_for_port "$superlink_port" "$superlink_pid" "the SuperLink" "$out/logs/superlink.log"
}
start_superlink
for i in "${!clients[@]}"; do
    subject=${clients[$i]}
    if is_native "$subject"; then
        # Plain HTTP on loopback, so a fresh key per start (a persistent --key needs TLS, as for
        # flwr's SuperNode); the node leaves when the run has finished.
        mkdir -p "$out/native"
        timeout "$limit" "$falltool" fl-client --superlink "127.0.0.1:$superlink_port" --insecure \
            --data "$prep" --subject "$subject" \
            --heartbeat-interval 10 --exit-when-run-finished --out "$out/native/$subject" \
            >"$out/logs/supernode-$subject.log" 2>&1 &
    else
        timeout "$limit" "$venv/bin/flower-supernode" --insecure --superlink "127.0.0.1:$superlink_port" \
            --host 127.0.0.1 --port "${ports[$((i + 1))]}" \
            --node-config "data=\"$prep\" subject=\"$subject\" falltool=\"$falltool\"" \
            >"$out/logs/supernode-$subject.log" 2>&1 &
    fi
    pids+=($!)
done
for i in "${!clients[@]}"; do
    # A native node listens on no port of its own: it only has to be alive.
    if is_native "${clients[$i]}"; then
        kill -0 "${pids[$((i + 1))]}" 2>/dev/null ||
            die "the fl-client of ${clients[$i]} exited; see $out/logs/supernode-${clients[$i]}.log"
        continue
    fi
    wait_for_port "${ports[$((i + 1))]}" "${pids[$((i + 1))]}" "the SuperNode of ${clients[$i]}" \
        "$out/logs/supernode-${clients[$i]}.log"
done

started=$SECONDS
# Submit the run, then follow its status: the flwr CLI is only a client of the SuperLink's
# Control API, so asking again after a SuperLink restart finds the run where it is.
"$venv/bin/flwr" run "$here" loopback --format json --run-config "$run_config" \
    >"$out/logs/flwr-submit.json" 2>"$out/logs/flwr-submit.log" ||
    die "flwr run could not submit the run; see $out/logs/flwr-submit.log"
run_id=$("$venv/bin/python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["run-id"])' "$out/logs/flwr-submit.json")
echo "loopback.sh: run $run_id submitted" >&2
run_status() {
    "$venv/bin/flwr" ls loopback --run-id "$run_id" --format json 2>/dev/null |
        "$venv/bin/python" -c 'import json,sys; print(json.load(sys.stdin)["runs"][0]["status"])' 2>/dev/null
}
# Until the run ends: with --state-file, a SuperLink that dies is restarted on its port and
# state (three times); without, the run is lost with it.
restarts=0 status=""
while :; do
    if ! kill -0 "$superlink_pid" 2>/dev/null; then
        [ "$state_file" = 1 ] || die "the SuperLink exited; see $out/logs/superlink.log"
        [ "$restarts" -lt 3 ] || die "the SuperLink exited a fourth time; see $out/logs/superlink.log"
        restarts=$((restarts + 1))
        echo "loopback.sh: the SuperLink exited after $((SECONDS - started)) s; restarting it ($restarts/3)" >&2
        start_superlink
    fi
    status=$(run_status || true)
    case $status in finished:*) break ;; esac
    [ $((SECONDS - started)) -lt "$limit" ] || die "run $run_id still ${status:-unknown} after $limit s"
    sleep 1
done
"$venv/bin/flwr" log "$run_id" loopback --show >"$out/logs/flwr-run.log" 2>&1 || true
# The run as the SuperLink saw it (status, times, its own count of the bytes on the wire).
"$venv/bin/flwr" ls loopback --run-id "$run_id" --format json >"$out/logs/flwr-ls.json" 2>/dev/null || true
[ "$status" = finished:completed ] || die "run $run_id ended $status; see $out/logs/flwr-run.log"
[ -f "$out/flower/run.json" ] || die "the ServerApp wrote no $out/flower/run.json; see $out/logs/flwr-run.log"
echo "loopback.sh: $rounds Flower rounds in $((SECONDS - started)) s; global weights in $out/flower/global" >&2
# Native nodes leave by themselves once the run has finished; each must have answered cleanly.
for i in "${!clients[@]}"; do
    is_native "${clients[$i]}" || continue
    pid=${pids[$((i + 1))]}
    for _ in $(seq 300); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    code=0
    wait "$pid" || code=$?
    [ "$code" = 0 ] || die "the fl-client of ${clients[$i]} exited $code; see $out/logs/supernode-${clients[$i]}.log"
done

if [ "$classifier" = 1 ]; then
    "$falltool" fl-sim --data "$prep" --autoencoder "$out/flower/global" \
        "${init_args[@]}" --out "$out/detector"
fi
