#!/usr/bin/env python3
"""Compares falltool's per-trial window counts with pandas' replay of the authors' loading.

Usage: compare_int16.py PANDAS_TRIALS.csv FALLTOOL_PREP int16|int32

PANDAS_TRIALS.csv is bench/sisfall/authors_int16.py's --trials-csv (committed as
cli-tests/fixtures/authors_int16/trials.csv); FALLTOOL_PREP a sisfall-prep folder made with
`--preset authors-exact` (compare with int16) or `--fall-windows momentum-both` (int32). Prints
the trials compared and every mismatch; exit 1 if there is one. Standard library only.
"""
import csv
import sys
from pathlib import Path


def main():
    pandas_csv, prep, dtype = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
    theirs = {(r["subject"], r["activity"], r["trial"]): r for r in csv.DictReader(open(pandas_csv))}
    ours = {(r["subject"], r["activity"], r["trial"]): r for r in csv.DictReader(open(prep / "trials.csv"))}
    mismatches = []
    for key, r in sorted(ours.items()):
        t = theirs.get(key)
        if t is None:
            mismatches.append(f"{'/'.join(key)}: not in {pandas_csv}")
            continue
        for mine, their in (("n_windows", f"windows_{dtype}"), ("kept_windows", f"kept_{dtype}")):
            if r[mine] != t[their]:
                mismatches.append(f"{'/'.join(key)}: {mine} {r[mine]}, pandas {t[their]}")
    missing = sorted(set(theirs) - set(ours))
    mismatches += [f"{'/'.join(k)}: not in falltool's trials.csv" for k in missing]
    windows = sum(int(r["n_windows"]) for r in ours.values())
    kept = sum(int(r["kept_windows"]) for r in ours.values())
    print(f"{len(ours)} trials, {windows} windows, {kept} kept; {len(mismatches)} differ from pandas ({dtype})")
    for m in mismatches[:20]:
        print("  " + m)
    sys.exit(1 if mismatches else 0)


if __name__ == "__main__":
    main()
