#!/usr/bin/env python3
"""Tables of scripts/experiment_synthetic.sh from its work folder (plain Python, no numpy):

  python3 scripts/experiment_table.py OUT

prints Markdown: the sanity rung, the pretraining curves summary, pseudo-box quality, the linear-probe table and the
low-label fine-tuning table (mean +- sample std (n), Welch t and two-sided p against random init / scratch and
against each PSA row's baseline), and the wall time per stage.
"""
import glob
import json
import math
import os
import re
import statistics
import sys


def betacf(a, b, x):
    # Continued fraction of the regularised incomplete beta function (modified Lentz).
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-14:
            break
    return h


def betainc(a, b, x):
    if x <= 0:
        return 0.0
    if x >= 1:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(1 - x))
    if x < (a + 1) / (a + b + 2):
        return front * betacf(a, b, x) / a
    return 1.0 - front * betacf(b, a, 1 - x) / b


def welch(x, y):
    """t, Welch df and two-sided p of mean(x) - mean(y); None when a side has < 2 values or no spread."""
    if len(x) < 2 or len(y) < 2:
        return None
    vx, vy = statistics.variance(x) / len(x), statistics.variance(y) / len(y)
    if vx + vy == 0:
        return None
    t = (statistics.mean(x) - statistics.mean(y)) / math.sqrt(vx + vy)
    df = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
    p = betainc(df / 2, 0.5, df / (df + t * t))
    return t, df, p


def cell(v):
    if not v:
        return "n/a"
    sd = statistics.stdev(v) if len(v) > 1 else 0.0
    return f"{statistics.mean(v):.2f} ± {sd:.2f} (n={len(v)})"


def test_cell(x, y):
    r = welch(x, y)
    if r is None:
        return "–"
    t, df, p = r
    return f"t={t:+.1f}, p={p:.2g}"


def load(path):
    with open(path) as f:
        return json.load(f)


def read_log(path):
    rows = []
    with open(path) as f:
        for line in f:
            d = json.loads(line)
            if "step" in d:
                rows.append(d)
    return rows


def config_value(run, key):
    """A value of the run's config.yaml: 'model.queue_size' is 'queue_size:' inside the top-level 'model:' block."""
    section, _, leaf = key.rpartition(".")
    inside = section == ""
    try:
        with open(os.path.join(run, "config.yaml")) as f:
            for line in f:
                if not line.startswith(" "):
                    inside = section == "" or line.startswith(section + ":")
                    if section == "" and line.startswith(leaf + ":"):
                        return line.split(":", 1)[1].split("#")[0].strip()
                    continue
                if inside and line.strip().startswith(leaf + ":"):
                    return line.split(":", 1)[1].split("#")[0].strip()
    except OSError:
        pass
    return None


def mean_of(rows, key):
    v = [r[key] for r in rows if key in r]
    return statistics.mean(v) if v else float("nan")


def main(out):
    order = ["supervised", "random", "scratch", "sc", "psa-sc", "dc", "psa-dc", "psa-sc-nolpa", "psa-sc-nobox", "psa-sc-oracle", "sc-fresh", "psa-sc-fresh"]
    baseline = {"psa-sc": "sc", "psa-dc": "dc", "psa-sc-nolpa": "sc", "psa-sc-nobox": "sc", "psa-sc-oracle": "psa-sc", "sc-fresh": "sc",
                "psa-sc-fresh": "psa-sc"}
    rank = {m: i for i, m in enumerate(order)}

    print("## Sanity rung: scratch on every label\n")
    lad = os.path.join(out, "ladder-scratch-all-v64")
    if os.path.exists(os.path.join(lad, "eval", "metrics.json")):
        m = load(os.path.join(lad, "eval", "metrics.json"))
        rows = read_log(os.path.join(lad, "log.jsonl"))
        line = (f"- test_v64 ({m['frames']} held-out frames): mIoU {100 * m['miou']:.2f} % over present classes, "
                f"{100 * m['miou_all_classes']:.2f} % over all 19 (SemanticKITTI convention), accuracy {100 * m['accuracy']:.2f} %")
        print(line)
        if os.path.exists(os.path.join(lad, "eval-train", "metrics.json")):
            t = load(os.path.join(lad, "eval-train", "metrics.json"))
            print(f"- its own training frames ({t['frames']}): mIoU {100 * t['miou']:.2f} %, accuracy {100 * t['accuracy']:.2f} %")
        n = len(rows)
        if n >= 100:
            print(f"- loss (CE + Lovász), mean of steps 1-50: {mean_of(rows[:50], 'loss'):.3f}; "
                  f"of the last 100 steps ({n - 99}-{n}): {mean_of(rows[-100:], 'loss'):.3f}; "
                  f"of steps {n - 199}-{n - 100}: {mean_of(rows[-200:-100], 'loss'):.3f}")
        print("\n| class | test IoU % |\n|---|---|")
        for g, (name, iou) in enumerate(zip(m["classes"], m["iou"])):
            gt = sum(m["matrix"][g])
            if iou is not None and g != m["ignore_class"]:
                print(f"| {name} | {100 * iou:.1f} ({gt} GT points) |")
    else:
        print("not run")

    print("\n## Pretraining curves (log.jsonl of each run)\n")
    print("| run | steps | queue K | chance 1/(K+1) | InfoNCE at queue full | InfoNCE last 50 | top-1 acc. first 50 | top-1 acc. last 50 | box loss first 50 | box loss last 50 | fg voxels / step |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for run in sorted(glob.glob(os.path.join(out, "pretrain-*-s*")), key=lambda p: (rank.get(re.sub(r"^pretrain-|-s\d+$", "", os.path.basename(p)), 99), p)):
        logf = os.path.join(run, "log.jsonl")
        if not os.path.exists(logf):
            continue
        rows = read_log(logf)
        if not rows:
            continue
        k = int(float(config_value(run, "model.queue_size") or 0))
        pooling = config_value(run, "model.pooling") or "cluster"
        keys, full = 0, len(rows)
        for i, r in enumerate(rows):
            keys += r.get("clusters", 0) if pooling == "cluster" else r.get("scenes", 0)
            if keys >= k:
                full = i
                break
        at_full = rows[full:full + 20]
        print(f"| {os.path.basename(run)} | {len(rows)} | {k} | {1 / (k + 1):.1e} | {mean_of(at_full, 'loss_contrastive'):.3f} (step {full + 1}) | "
              f"{mean_of(rows[-50:], 'loss_contrastive'):.3f} | {mean_of(rows[:50], 'accuracy'):.3f} | {mean_of(rows[-50:], 'accuracy'):.3f} | "
              f"{mean_of(rows[:50], 'loss_box'):.3f} | {mean_of(rows[-50:], 'loss_box'):.3f} | {mean_of(rows, 'foreground_voxels'):.0f} |")

    for name, sub in (("fitted (psa-fitboxes --eval)", "boxes"),):
        f = os.path.join(out, sub, "summary.json")
        if os.path.exists(f) and "eval" in load(f):
            print(f"\n## Pseudo-box quality on the pretraining set, {name}\n")
            print("| class | objects | accepted | median BEV IoU | median yaw error mod 180° |\n|---|---|---|---|---|")
            for cls, s in sorted(load(f)["eval"].items()):
                print(f"| {cls} | {s.get('objects')} | {s.get('accepted')} | {s.get('median_bev_iou', 0):.3f} | "
                      f"{s.get('median_yaw_error_mod180_deg', 0):.2f} |")
    for sub in ("boxes", "boxes_oracle"):
        f = os.path.join(out, sub, "summary.json")
        if os.path.exists(f):
            st = load(f).get("stats", {})
            acc = st.get("accepted", {}).get("mean")
            if acc is not None:
                print(f"\n{sub}: accepted boxes per frame, mean {acc:.1f}")

    views = os.path.join(out, "views.tsv")
    if os.path.exists(views):
        acc = {}
        for line in open(views):
            _, mode, *nums = line.split("\t")
            acc.setdefault(mode, []).append([int(x) for x in nums])
        print("\n## The two views of psa-train (psa-augment on every 4th pretraining frame; mean per frame)\n")
        print("| views | frames | points original | query | key | boxes original | query | key |\n|---|---|---|---|---|---|---|---|")
        for mode, rows in sorted(acc.items()):
            means = [statistics.mean(r[i] for r in rows) for i in range(6)]
            print(f"| {mode} | {len(rows)} | " + " | ".join(f"{m:.0f}" if i < 3 else f"{m:.1f}" for i, m in enumerate(means)) + " |")

    frozen = sorted(glob.glob(os.path.join(out, "frozen-*", "log.jsonl")))
    if frozen:
        print("\n## Frozen pretext: each checkpoint re-run at learning rate 0 on the same frames\n")
        print("Means over the steps after the checkpoint's own key encoder has rewritten the whole queue; the training "
              "columns are the training log's mean over the 10 steps before the checkpoint (a queue of mixed encoder ages).\n")
        print("| run | at step | key momentum | steps measured | InfoNCE | top-1 acc. | cos(q, k+) | mean cos(q, queue) | "
              "queue mean cos | queue eff. rank | training InfoNCE | training top-1 |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for f in frozen:
            run = os.path.dirname(f)
            mt = re.match(r"frozen-(.+)-s(\d+)-at(m0-)?(\d+)$", os.path.basename(run))
            if not mt:
                continue
            method, seed, m0, at = mt.group(1), mt.group(2), mt.group(3), int(mt.group(4))
            rows = read_log(f)
            queue = int(config_value(run, "model.queue_size") or 0)
            filled, start = 0, None
            for i, r in enumerate(rows):
                filled += r.get("clusters", 0)
                if start is None and filled >= queue:
                    start = i + 1
            measured = rows[start:] if start is not None else []
            source = os.path.join(out, f"pretrain-{method}-s{seed}", "log.jsonl")
            train_rows = [r for r in read_log(source) if at - 10 < r["step"] <= at] if at > 0 and os.path.exists(source) else []
            fmt = lambda v, d=3: "–" if v != v else f"{v:.{d}f}"
            print(f"| {method} s{seed} | {at} | {'0 (key = query)' if m0 else '1 (as stored)'} | {len(measured)} | "
                  f"{fmt(mean_of(measured, 'loss_contrastive'))} | {fmt(mean_of(measured, 'accuracy'))} | "
                  f"{fmt(mean_of(measured, 'cos_positive'))} | {fmt(mean_of(measured, 'cos_negative'))} | "
                  f"{fmt(mean_of(measured, 'queue_cosine'))} | {fmt(mean_of(measured, 'queue_rank'), 1)} | "
                  f"{fmt(mean_of(train_rows, 'loss_contrastive'))} | {fmt(mean_of(train_rows, 'accuracy'))} |")

    print("\n## Linear probe (mIoU %, frozen backbone, 1 labelled frame of each of the 40 fine-tuning scenes)\n")
    probe = {}
    for f in glob.glob(os.path.join(out, "probe-*", "metrics.json")):
        name = os.path.basename(os.path.dirname(f))
        mt = re.match(r"probe-([a-z0-9]+)-(.+)-s(\d+)$", name)
        if mt:
            probe.setdefault(mt.group(1), {}).setdefault(mt.group(2), []).append(100 * load(f)["miou"])
    if probe:
        sensors = sorted(probe, key=lambda s: ["v64", "v32", "nusc32", "o128"].index(s) if s in ["v64", "v32", "nusc32", "o128"] else 9)
        print("| backbone | " + " | ".join(f"{s} mIoU | vs random | vs baseline" for s in sensors) + " |")
        print("|---" * (1 + 3 * len(sensors)) + "|")
        methods = sorted({m for s in probe for m in probe[s]}, key=lambda m: rank.get(m, 99))
        for m in methods:
            cells = []
            for s in sensors:
                v = probe[s].get(m, [])
                cells.append(cell(v))
                cells.append(test_cell(v, probe[s].get("random", [])) if m != "random" else "–")
                b = baseline.get(m)
                cells.append(test_cell(v, probe[s].get(b, [])) + f" vs {b}" if b else "–")
            print(f"| {m} | " + " | ".join(cells) + " |")

    print("\n## Low-label fine-tuning (mIoU %, psa-eval on every point of the held-out test scenes)\n")
    ft = {}
    for f in glob.glob(os.path.join(out, "ft-*", "eval", "metrics.json")):
        name = os.path.basename(os.path.dirname(os.path.dirname(f)))
        mt = re.match(r"ft-([a-z0-9]+)-n(\d+)-(.+?)(?:-p(\d+))?-f(\d+)$", name)
        if mt:
            key = f"{mt.group(1)}, {mt.group(2)} labelled frames"
            ft.setdefault(key, {}).setdefault(mt.group(3), []).append(100 * load(f)["miou"])
    if ft:
        print("| target, split | method | mIoU | vs scratch | vs baseline |\n|---|---|---|---|---|")
        for s in sorted(ft):
            for m in sorted(ft[s], key=lambda m: rank.get(m, 99)):
                v = ft[s][m]
                b = baseline.get(m)
                print(f"| {s} | {m} | {cell(v)} | {test_cell(v, ft[s].get('scratch', [])) if m != 'scratch' else '–'} | "
                      f"{(test_cell(v, ft[s].get(b, [])) + ' vs ' + b) if b else '–'} |")

    times = os.path.join(out, "times.tsv")
    if os.path.exists(times):
        print("\n## Wall time\n")
        per, stages = {}, {}
        for line in open(times):
            name, _, sec = line.rstrip("\n").split("\t")
            if name.startswith("stage:"):
                stages.setdefault(name[6:], []).append(int(sec))
            else:
                kind = re.sub(r"-(s|p|f)\d+.*$", "", name)
                kind = re.sub(r"^(probe|ft)-[a-z0-9]+-.*", r"\1", kind)
                per.setdefault(kind, []).append(int(sec))
        for stage, v in stages.items():
            print(f"- stage {stage}: {sum(v)} s of wall time over {len(v)} invocation(s) (parallel instances overlap)")
        for kind, v in sorted(per.items()):
            print(f"- {kind}: {len(v)} run(s), {sum(v)} s in all, {statistics.mean(v):.0f} s each on average")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: experiment_table.py OUT")
    main(sys.argv[1])
