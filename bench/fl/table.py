"""Prints issue 14's SF2D table (markdown) from fl-sim run folders.

Usage: table.py LABEL=RUN[:EVAL] ...

RUN is an fl-sim output folder (metrics.json, and time.txt from GNU `time -v` as
bench/fl/full_protocol.sh writes it); EVAL, when given, an `fl-sim --evaluate-model RUN` folder
(or `--autoencoder RUN` with the same seed) whose streaming evaluation and window metrics are
used, after checking that its confusion matrix is RUN's (for runs made before fl-sim had
them). Standard library only.
"""
import json
import re
import sys
from pathlib import Path


def pct(x):
    return "–" if x is None else f"{100 * x:.2f}"


def wall_and_memory(run):
    t = run / "time.txt"
    if not t.is_file():
        return "–", "–"
    text = t.read_text()
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", text).group(1)
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", text).group(1))
    parts = [float(p) for p in wall.split(":")]
    seconds = sum(p * 60 ** (len(parts) - 1 - i) for i, p in enumerate(parts))
    return f"{int(seconds // 60)} min {int(seconds % 60)} s", f"{rss / 2**20:.2f} GB"


def row(label, run, evaluation):
    m = json.loads((run / "metrics.json").read_text())
    w = m["d"]["window"]
    streaming = m["d"].get("streaming")
    if evaluation:
        again = json.loads((evaluation / "metrics.json").read_text())["d"]
        assert again["window"]["confusion"] == w["confusion"], f"{evaluation} does not reproduce {run}"
        # The evaluation's metrics hold every convention (older runs' lack some).
        w, streaming = again["window"], again["streaming"]
    a, f = w["adl_positive"], w["fall_positive"]
    s = streaming["overall"] if streaming else None
    wall, mem = wall_and_memory(run)
    cells = [
        label,
        pct(w["accuracy"]),
        f"{pct(a['precision'])} / {pct(a['recall'])} / {pct(a['f1'])}",
        f"{pct(f['precision'])} / {pct(f['recall'])} / {pct(f['f1'])}",
        f"{s['fall_trials_detected']} / {s['fall_trials']} ({pct(s['sensitivity'])})" if s else "–",
        f"{s['false_alarms_per_hour']:.2f}" if s else "–",
        "–" if not s or s["latency_s"]["median"] is None else f"{s['latency_s']['median']:.2f}",
        wall,
        mem,
    ]
    return "| " + " | ".join(cells) + " |"


def main():
    print("| run | accuracy % | paper's P / R / F1 (ADL positive) | fall P / R / F1 | streaming: falls detected | false alarms / h ADL | median latency s | wall | peak memory |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("| paper FL | 99.19 | 99.69 / 99.47 / 99.58 | – | – | – | – | – | – |")
    print("| paper CL | 99.33 | 99.67 / 99.63 / 99.65 | – | – | – | – | – | – |")
    for arg in sys.argv[1:]:
        label, paths = arg.split("=", 1)
        run, _, evaluation = paths.partition(":")
        print(row(label, Path(run), Path(evaluation) if evaluation else None))


if __name__ == "__main__":
    main()
