#!/usr/bin/env python3
"""Summarises scripts/experiment_detection.sh: KITTI AP R40 (moderate) per method and labelled split, mean +- sample
standard deviation over the training seeds, from OUT/eval/NAME-SPLIT-sSEED/metrics.json (psa-eval --task detection),
and a second table of Welch's t-test of each method against scratch on the same split (two-sided p).

Usage: scripts/experiment_detection_table.py OUT   (prints a Markdown table)
"""
import json
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from experiment_table import welch  # noqa: E402  (the segmentation table's Welch test, same folder)

# (column title, class, metric, overlap set): strict is IoU 0.7 for Car and 0.5 for Pedestrian/Cyclist, loose 0.5/0.25.
COLUMNS = [
    ("Car 3D 0.7", "Car", "3d", "strict"),
    ("Car BEV 0.7", "Car", "bev", "strict"),
    ("Car 3D 0.5", "Car", "3d", "loose"),
    ("Ped. 3D 0.5", "Pedestrian", "3d", "strict"),
    ("Ped. 3D 0.25", "Pedestrian", "3d", "loose"),
    ("Cyc. 3D 0.5", "Cyclist", "3d", "strict"),
    ("Cyc. 3D 0.25", "Cyclist", "3d", "loose"),
]
RUN = re.compile(r"^(?P<name>.+)-(?P<split>all|\d+)-s(?P<seed>\d+)$")


def mean_std(values):
    if not values:
        return "-"
    m = sum(values) / len(values)
    if len(values) < 2:
        return f"{m:.1f}"
    s = math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))
    return f"{m:.1f} ± {s:.1f}"


def main():
    if len(sys.argv) != 2:
        sys.stderr.write(__doc__)
        return 2
    evals = os.path.join(sys.argv[1], "eval")
    if not os.path.isdir(evals):
        sys.stderr.write(f"experiment_detection_table.py: no folder {evals} (run the eval stage)\n")
        return 1
    cells, valid = {}, {}
    for run in sorted(os.listdir(evals)):
        m = RUN.match(run)
        path = os.path.join(evals, run, "metrics.json")
        if not m or not os.path.exists(path):
            continue
        with open(path) as f:
            entries = json.load(f)["entries"]
        key = (m["split"], m["name"])
        for title, cls, metric, overlap in COLUMNS:
            for e in entries:
                if (e["class"], e["metric"], e["difficulty"], e["overlap_set"]) == (cls, metric, "moderate", overlap):
                    cells.setdefault(key, {}).setdefault(title, []).append(e["ap_r40"])
                    valid[cls] = e["valid_gt"]
        cells.setdefault(key, {}).setdefault("n", []).append(int(m["seed"]))
    if not cells:
        sys.stderr.write(f"experiment_detection_table.py: no NAME-SPLIT-sSEED/metrics.json under {evals}\n")
        return 1
    order = lambda split: (split != "all", int(split) if split.isdigit() else 0)
    print("KITTI AP R40, moderate, mean ± std over the training seeds (n); valid moderate GT objects: " +
          ", ".join(f"{c} {n}" for c, n in sorted(valid.items())) + ".\n")
    print("| split | method | n | " + " | ".join(c[0] for c in COLUMNS) + " |")
    print("|---|---|---|" + "---|" * len(COLUMNS))
    for split, name in sorted(cells, key=lambda k: (order(k[0]), k[1] != "scratch", k[1])):
        row = cells[(split, name)]
        label = "all" if split == "all" else f"{split} %"
        print(f"| {label} | {name} | {len(row['n'])} | " + " | ".join(mean_std(row.get(c[0], [])) for c in COLUMNS) + " |")
    print("\nWelch's t-test against scratch on the same split: t and two-sided p (– where a side has fewer than 2 runs or no spread).\n")
    print("| split | method | " + " | ".join(c[0] for c in COLUMNS) + " |")
    print("|---|---|" + "---|" * len(COLUMNS))
    for split, name in sorted(cells, key=lambda k: (order(k[0]), k[1])):
        if name == "scratch" or (split, "scratch") not in cells:
            continue
        row, base = cells[(split, name)], cells[(split, "scratch")]
        tests = []
        for c in COLUMNS:
            r = welch(row.get(c[0], []), base.get(c[0], []))
            tests.append("–" if r is None else f"{r[0]:+.1f}, p={r[2]:.2g}")
        label = "all" if split == "all" else f"{split} %"
        print(f"| {label} | {name} | " + " | ".join(tests) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
