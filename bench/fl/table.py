"""BENCHMARKS.md's SF2D tables (fl-sim section), rebuilt from the committed run records.

Usage: table.py [RECORDS]        (default: bench/fl/runs beside this script)

A record is a folder RUN-sSEED written by bench/fl/full_protocol.sh: metrics.json,
manifest.json, timing.json, model/config.json, time.txt (GNU time -v), load.txt and build.txt. Prints
three markdown blocks, each opened by an HTML comment naming it, which BENCHMARKS.md holds
verbatim (a test checks that):
- `seeds`: per protocol row, mean ± sd over the seeds (sample sd) and min–max;
- `paper`: each paper figure against the spread of the matching rows;
- `runs`: every record, one row.
Standard library only.
"""
import json
import re
import statistics
import sys
from pathlib import Path

# Row order and labels; a record's name is one of these followed by -sSEED.
ROWS = {
    "authors-fl": "authors FL, no L2",
    "authors-cl": "authors CL, no L2",
    "exact-fl": "authors-exact FL, no L2",
    "exact-cl": "authors-exact CL, no L2",
    "authors-fl-128": "authors FL, paper-era LSTM 128 / batch 128",
    "authors-cl-128": "authors CL, paper-era LSTM 128 / batch 128",
    "si-fl-nol2": "SI FL, no L2 (the default)",
    "si-cl-nol2": "SI CL, no L2 (the default)",
    "authors-fl-l2": "authors FL, L2 0.01",
    "authors-cl-l2": "authors CL, L2 0.01",
}
# The paper's Table (accuracy, precision, recall, F1; binary, ADL positive) and the rows whose
# protocol it is compared with.
PAPER = {
    "FL": ((99.19, 99.69, 99.47, 99.58), ["authors-fl", "exact-fl", "authors-fl-128", "si-fl-nol2"]),
    "CL": ((99.33, 99.67, 99.63, 99.65), ["authors-cl", "exact-cl", "authors-cl-128", "si-cl-nol2"]),
}
RECORD = re.compile(r"^(?P<row>.+)-s(?P<seed>\d+)$")


def figures(record):
    """The figures a table shows, in percent (streaming sensitivity too), per record."""
    m = json.loads((record / "metrics.json").read_text())
    w = m["d"]["window"]
    a, f = w["adl_positive"], w["fall_positive"]
    s = m["d"]["streaming"]["overall"]
    return {
        "accuracy": 100 * w["accuracy"],
        "precision": 100 * a["precision"],
        "recall": 100 * a["recall"],
        "f1": 100 * a["f1"],
        "fall_f1": 100 * f["f1"],
        "detected": 100 * s["sensitivity"],
        "detected_count": f"{s['fall_trials_detected']} / {s['fall_trials']}",
        "false_alarms_per_hour": s["false_alarms_per_hour"],
        "wall_s": wall_seconds(record),
        "rss_gb": peak_rss_gb(record),
    }


def wall_seconds(record):
    text = (record / "time.txt").read_text()
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", text).group(1)
    parts = [float(p) for p in wall.split(":")]
    return sum(p * 60 ** (len(parts) - 1 - i) for i, p in enumerate(parts))


def peak_rss_gb(record):
    text = (record / "time.txt").read_text()
    return int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", text).group(1)) / 2**20


def minutes(seconds):
    return f"{int(seconds // 60)} min {int(round(seconds % 60)):02d} s"


def spread(values, digits=2):
    """mean ± sd (min–max); a single value as itself."""
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    mean, sd = statistics.mean(values), statistics.stdev(values)
    return f"{mean:.{digits}f} ± {sd:.{digits}f} ({min(values):.{digits}f}–{max(values):.{digits}f})"


def load(records):
    rows = {}
    for record in sorted(records.iterdir()):
        m = RECORD.match(record.name)
        if not m or not (record / "metrics.json").is_file():
            continue
        if m["row"] not in ROWS:
            raise SystemExit(f"{record}: unknown row {m['row']!r} (known: {', '.join(ROWS)})")
        rows.setdefault(m["row"], []).append((int(m["seed"]), figures(record)))
    for runs in rows.values():
        runs.sort(key=lambda r: r[0])
    return rows


def seeds_table(rows):
    out = [
        "<!-- table.py seeds -->",
        "| row | seeds | accuracy % | paper's precision % (ADL positive) | recall % | F1 % | fall-class F1 % | streaming: fall trials detected % | false alarms / h ADL | wall (mean) | peak RSS (max) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, label in ROWS.items():
        runs = rows.get(key)
        if not runs:
            continue
        col = lambda name: [f[name] for _, f in runs]  # noqa: E731
        out.append("| " + " | ".join([
            label,
            ", ".join(str(s) for s, _ in runs),
            spread(col("accuracy")),
            spread(col("precision")),
            spread(col("recall")),
            spread(col("f1")),
            spread(col("fall_f1")),
            spread(col("detected")),
            spread(col("false_alarms_per_hour")),
            minutes(statistics.mean(col("wall_s"))),
            f"{max(col('rss_gb')):.2f} GB",
        ]) + " |")
    return "\n".join(out)


def paper_table(rows):
    """Whether each paper figure lies within our seeds' min–max, and how many sd from the mean."""
    out = [
        "<!-- table.py paper -->",
        "| paper figure | value | row | our mean ± sd (min–max) | inside our min–max? | (paper − mean) / sd |",
        "|---|---|---|---|---|---|",
    ]
    names = ("accuracy", "precision", "recall", "f1")
    for mode, (paper, keys) in PAPER.items():
        for key in keys:
            runs = rows.get(key)
            if not runs:
                continue
            for name, value in zip(names, paper):
                ours = [f[name] for _, f in runs]
                # Inside the spread as printed: the paper gives two decimals.
                printed = [round(v, 2) for v in ours]
                seeds = f"{len(ours)} seed{'s' if len(ours) > 1 else ''}"
                if len(ours) > 1:
                    inside = "yes" if min(printed) <= value <= max(printed) else "**no**"
                    sd = statistics.stdev(ours)
                    z = f"{(value - statistics.mean(ours)) / sd:+.1f}" if sd > 0 else "–"
                else:
                    inside = z = "– (one seed)"
                out.append(
                    f"| {mode} {name} | {value:.2f} | {ROWS[key]} ({seeds}) | "
                    f"{spread(ours)} | {inside} | {z} |"
                )
    return "\n".join(out)


def runs_table(rows):
    out = [
        "<!-- table.py runs -->",
        "| row | seed | accuracy % | paper's P / R / F1 (ADL positive) | fall-class F1 % | streaming: falls detected | false alarms / h ADL | wall | peak RSS |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, label in ROWS.items():
        for seed, f in rows.get(key, []):
            out.append(
                f"| {label} | {seed} | {f['accuracy']:.2f} | {f['precision']:.2f} / "
                f"{f['recall']:.2f} / {f['f1']:.2f} | {f['fall_f1']:.2f} | "
                f"{f['detected_count']} ({f['detected']:.2f} %) | {f['false_alarms_per_hour']:.2f} | "
                f"{minutes(f['wall_s'])} | {f['rss_gb']:.2f} GB |"
            )
    return "\n".join(out)


def main():
    records = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "runs"
    rows = load(records)
    print("\n\n".join([seeds_table(rows), paper_table(rows), runs_table(rows)]))


if __name__ == "__main__":
    main()
