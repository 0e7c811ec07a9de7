#!/usr/bin/env python3
"""Box errors of a detector's label_2 predictions against the GT label_2 files: each GT object of a class takes
the nearest prediction of that class (BEV centre distance in the camera's x-z plane, within --radius m, score
above --min-score) and the script prints the mean and median errors of the bottom (camera y, down positive: a
positive error is a box placed too low), the height, length and width, and the median BEV centre distance.

Usage: scripts/detection_errors.py GT_LABEL_DIR PRED_DIR [--class Car] [--radius 1.0] [--min-score 0.3]
"""
import argparse
import math
import os
import statistics
import sys


def read_objects(path, wanted):
    objects = []
    if not os.path.exists(path):
        return objects
    with open(path) as f:
        for number, line in enumerate(f, 1):
            fields = line.split()
            if not fields or fields[0] != wanted:
                continue
            if len(fields) < 15:
                raise SystemExit(f"{path}:{number}: {len(fields)} fields, a label_2 line has 15 or 16")
            h, w, l = map(float, fields[8:11])
            x, y, z = map(float, fields[11:14])
            score = float(fields[15]) if len(fields) > 15 else 1.0
            objects.append({"x": x, "y": y, "z": z, "h": h, "w": w, "l": l, "score": score})
    return objects


def describe(name, values):
    return f"{name}: mean {statistics.mean(values):+.3f} median {statistics.median(values):+.3f} median |.| {statistics.median(map(abs, values)):.3f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gt")
    ap.add_argument("pred")
    ap.add_argument("--class", dest="cls", default="Car")
    ap.add_argument("--radius", type=float, default=1.0)
    ap.add_argument("--min-score", type=float, default=0.3)
    a = ap.parse_args()
    for folder in (a.gt, a.pred):
        if not os.path.isdir(folder):
            print(f"detection_errors.py: {folder} is not a folder", file=sys.stderr)
            return 1
    bottom, height, length, width, centre = [], [], [], [], []
    gt_total = 0
    for name in sorted(os.listdir(a.pred)):
        if not name.endswith(".txt"):
            continue
        truth = read_objects(os.path.join(a.gt, name), a.cls)
        found = [p for p in read_objects(os.path.join(a.pred, name), a.cls) if p["score"] > a.min_score]
        gt_total += len(truth)
        for g in truth:
            best, best_d = None, a.radius
            for p in found:
                d = math.hypot(p["x"] - g["x"], p["z"] - g["z"])
                if d < best_d:
                    best, best_d = p, d
            if best is None:
                continue
            bottom.append(best["y"] - g["y"])
            height.append(best["h"] - g["h"])
            length.append(best["l"] - g["l"])
            width.append(best["w"] - g["w"])
            centre.append(best_d)
    print(f"{a.cls}: {len(bottom)} of {gt_total} GT objects matched within {a.radius} m (score > {a.min_score})")
    if not bottom:
        return 0
    for label, values in (("bottom (m, + = too low)", bottom), ("height (m)", height), ("length (m)", length), ("width (m)", width)):
        print("  " + describe(label, values))
    print(f"  BEV centre distance: median {statistics.median(centre):.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
