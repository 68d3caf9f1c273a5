#!/usr/bin/env bash
# Parity and speed of `falltool train-localizer` against scikit-learn on the calib2021
# fingerprints (4104 rows, 6 anchors, 4 sessions), same split, same preprocessing, one run.
#
# usage: bench/localizer/run.sh [--smoke] [FALLTOOL] [THREADS]   (scikit-learn from the
#        reference venv .ci/setup makes, FALLTOOL_BENCH_PYTHON; skipped by name without it)
#   --smoke  one fast model (the decision tree) instead of six.
#   SK_GP=1  also run scikit-learn's Gaussian process on the hold-out split (1.5-6 min
#            depending on load; its leave-one-session-out takes ~15 min per feature set and
#            is never run here).
#
# 1. falltool's default run (six models, both feature sets, hold-out + leave-one-session-out):
#    wall time, and every model's mean distance error (MDE).
# 2. scikit-learn's six models on falltool's split (OUT/split.csv): MDE and fit + predict time
#    (single-threaded, OMP/BLAS threads = 1; the random forest also with n_jobs = THREADS).
# 3. falltool per model (--models M), hold-out only (2 fits) and both protocols (10 fits),
#    THREADS threads: evaluation seconds from timing.json, against scikit-learn's sum.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../lib.sh"
bench_parse_smoke "$@"
set -- "${bench_args[@]}"
root=$bench_repo
bin=${1:-$bench_bin}
threads=${2:-2}
models=(svr random-forest decision-tree mlp gradient-boosting gaussian-process)
[ "$bench_smoke" = 1 ] && models=(decision-tree)
fast=$(IFS=,; echo "${models[*]}" | sed 's/,gaussian-process//')
data=$root/../shared/data/rssi/calib2021/calibration/calibration_df.csv
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export RAYON_NUM_THREADS=$threads
cols=(--x-col x --y-col y --rssi-cols 'rssi_*')
groups=(--time-col ts --time-unit ns --group-gap 60)
echo "falltool: $bin ($threads threads); data: $data; $(date -u +%FT%TZ); load: $(cut -d' ' -f1-3 /proc/loadavg)"
/usr/bin/time -f "falltool default run (${#models[@]} models x 2 feature sets x 2 protocols, refit): wall %e s, peak RSS %M KB" \
  "$bin" -q train-localizer --fingerprint "$data" "${cols[@]}" "${groups[@]}" --threads "$threads" \
  --models "$(IFS=,; echo "${models[*]}")" --out "$work/ours" >/dev/null
bench_has_python "localizer reference (scikit-learn)" "$FALLTOOL_BENCH_PYTHON" sklearn numpy pandas || exit 0
sk() { PYTHONWARNINGS=ignore OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 "$FALLTOOL_BENCH_PYTHON" "$here/sklearn_parity.py" "$data" "$work/ours/split.csv" "$@"; }
touch "$work/sk_rf.jsonl"
for fs in raw with-new-features; do
  for proto in holdout leave-one-session-out; do
    sk --features "$fs" --protocol "$proto" --models "$fast" >> "$work/sk.jsonl"
    if [ "$bench_smoke" = 0 ]; then
      sk --features "$fs" --protocol "$proto" --models random-forest --n-jobs "$threads" >> "$work/sk_rf.jsonl"
    fi
  done
  if [ "${SK_GP:-0}" = 1 ]; then
    sk --features "$fs" --protocol holdout --models gaussian-process >> "$work/sk.jsonl"
  fi
done
for m in "${models[@]}"; do
  "$bin" -q train-localizer --fingerprint "$data" "${cols[@]}" --models "$m" --threads "$threads" --out "$work/h-$m" >/dev/null
  "$bin" -q train-localizer --fingerprint "$data" "${cols[@]}" "${groups[@]}" --models "$m" --threads "$threads" --out "$work/a-$m" >/dev/null
done
python3 - "$work" "$threads" "${models[@]}" <<'PY'
import json, sys
work, threads, models = sys.argv[1], sys.argv[2], sys.argv[3:]
res = json.load(open(f"{work}/ours/results.json"))["results"]
det = json.load(open(f"{work}/ours/timing.json"))
sk = [json.loads(l) for l in open(f"{work}/sk.jsonl")]
sk_rf = [json.loads(l) for l in open(f"{work}/sk_rf.jsonl")]
ours = {(r["model"], r["feature_set"], r["protocol"]): r["mean_distance_error"] for r in res}
print(f"\nfalltool default run: evaluation {det['evaluation_seconds']:.1f} s + refit of the chosen model {det['refit_seconds']:.1f} s")
print("\nMDE (m), same split and preprocessing:")
print(f"{'protocol':<22} {'features':<18} {'model':<18} {'falltool':>9} {'sklearn':>9} {'diff %':>7}")
for s in sk:
    k = (s["model"], s["features"], s["protocol"])
    o = ours[k]
    print(f"{k[2]:<22} {k[1]:<18} {k[0]:<18} {o:9.4f} {s['mde']:9.4f} {100*(o-s['mde'])/s['mde']:+7.1f}")
print(f"\nfit + predict seconds per model (falltool {threads} threads; scikit-learn 1 thread, forest also n_jobs={threads}):")
print(f"{'model':<18} {'fits':<22} {'falltool':>9} {'sklearn':>9} {'speed-up':>8} {'sk n_jobs':>9} {'speed-up':>8}")
for m in models:
    for label, run, protos in [("hold-out (2 fits)", "h", {"holdout"}),
                               ("both protocols (10)", "a", {"holdout", "leave-one-session-out"})]:
        ours_s = json.load(open(f"{work}/{run}-{m}/timing.json"))["evaluation_seconds"]
        mine = [s for s in sk if s["model"] == m and s["protocol"] in protos]
        if len({s["protocol"] for s in mine}) < len(protos):
            print(f"{m:<18} {label:<22} {ours_s:9.2f} {'-':>9}")
            continue
        t = sum(s["fit_predict_seconds"] for s in mine)
        line = f"{m:<18} {label:<22} {ours_s:9.2f} {t:9.2f} {t/ours_s:8.1f}"
        if m == "random-forest" and sk_rf:
            t2 = sum(s["fit_predict_seconds"] for s in sk_rf if s["protocol"] in protos)
            line += f" {t2:9.2f} {t2/ours_s:8.1f}"
        print(line)
PY
