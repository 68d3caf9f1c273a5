#!/usr/bin/env python3
"""Reference numbers for combine-reliability, computed independently with SciPy.

Writes cli-tests/fixtures/reliability_reference.json. Run: python3 scripts/make_reliability_fixture.py
(needs scipy and numpy from PyPI). Only the numbers and this script are committed.
"""
import json
import pathlib

import numpy as np
from scipy import stats

out = {"note": "scipy.stats.binomtest(k, n).proportion_ci(0.95, method='wilson'); "
               "Monte Carlo with numpy default_rng(12345), 4,000,000 draws from Beta(1+s, 1+f) "
               "per rate; percentiles with numpy's default linear method; exact means are "
               "products of Beta means."}

wilson = []
for k, n in [(972, 980), (57, 60), (0, 10), (10, 10), (31, 9842), (5, 7)]:
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    wilson.append({"successes": k, "trials": n, "low": ci.low, "high": ci.high})
out["wilson"] = wilson

# A chain given as counts: detector tp/fn/tn/fp, navigation successes/trials, confirmer tp/fn/tn/fp.
det = dict(tp=972, fn=8, tn=9811, fp=31)
nav = dict(successes=57, trials=60)
conf = dict(tp=190, fn=10, tn=180, fp=20)
triggers_per_day = 3.0
rng = np.random.default_rng(12345)
N = 4_000_000
se_d = rng.beta(1 + det["tp"], 1 + det["fn"], N)
p_n = rng.beta(1 + nav["successes"], 1 + nav["trials"] - nav["successes"], N)
se_c = rng.beta(1 + conf["tp"], 1 + conf["fn"], N)
fp_c = rng.beta(1 + conf["fp"], 1 + conf["tn"], N)  # 1 - specificity

strict_recall = se_d * p_n * se_c
escalate_recall = se_d * (p_n * se_c + 1 - p_n)
strict_fa = triggers_per_day * p_n * fp_c
escalate_fa = triggers_per_day * (p_n * fp_c + 1 - p_n)


def summary(x):
    return {"median": float(np.percentile(x, 50)), "low95": float(np.percentile(x, 2.5)),
            "high95": float(np.percentile(x, 97.5)), "mean": float(np.mean(x))}


def beta_mean(s, f):
    return (1 + s) / (2 + s + f)


out["chain"] = {
    "detector": det, "navigation": nav, "confirmer": conf, "triggers_per_day": triggers_per_day,
    "strict": {"recall": summary(strict_recall), "false_alarms_per_day": summary(strict_fa),
               "recall_exact_mean": beta_mean(det["tp"], det["fn"]) * beta_mean(nav["successes"], nav["trials"] - nav["successes"]) * beta_mean(conf["tp"], conf["fn"])},
    "escalate": {"recall": summary(escalate_recall), "false_alarms_per_day": summary(escalate_fa)},
}
path = pathlib.Path(__file__).resolve().parent.parent / "cli-tests" / "fixtures" / "reliability_reference.json"
path.write_text(json.dumps(out, indent=2) + "\n")
print(path)
