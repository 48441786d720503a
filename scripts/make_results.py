#!/usr/bin/env python3
"""Tables and figures of doc/results.md from the outputs of scripts/experiments.sh.

    python3 scripts/make_results.py WORK_DIR [--figures DIR]

Reads every hocp_bench output under WORK_DIR (summary.json, <method>.csv and the bench log
with one line per target), writes WORK_DIR/results_tables.md and the PR-curve figures
results_*.png into --figures (default WORK_DIR/figures). Per-target correctness comes from
the bench log ("scene S im I obj O: err E diam"), scores from the BOP CSV; the PR curve
pools one hypothesis per target at z = 0.08 as hocp_bench does (doc/eval.md).
"""
import argparse
import json
import math
import os
import re
import statistics
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

OBJECT_NAMES = {1: "ape", 5: "can", 6: "cat", 8: "driller", 9: "duck", 10: "eggbox",
                11: "glue", 12: "holepuncher"}
STUDY_OBJECTS = [1, 8]
LINE = re.compile(r"^\[(?P<m>[^\]]+)\] \d+/\d+ scene (?P<s>\d+) im (?P<i>\d+) obj (?P<o>\d+): "
                  r"(?:err (?P<e>[0-9.eE+-]+|inf|nan) diam|failed)(?:.*?, (?P<t>[0-9.]+) s,)?")


def read_targets(log_path, csv_path, method):
    """{(scene, im, obj): {"err": fraction of the diameter, "score": s, "sec": t}}."""
    targets = {}
    if not os.path.exists(log_path):
        return targets
    with open(log_path) as f:
        for line in f:
            m = LINE.match(line)
            if not m or m.group("m") != method:
                continue
            err = float(m.group("e")) if m.group("e") else math.inf
            key = (int(m.group("s")), int(m.group("i")), int(m.group("o")))
            targets[key] = {"err": err, "score": -math.inf,
                            "sec": float(m.group("t")) if m.group("t") else math.nan}
    if os.path.exists(csv_path):
        with open(csv_path) as f:
            next(f, None)
            for line in f:
                p = line.strip().split(",")
                if len(p) < 7:
                    continue
                key = (int(p[0]), int(p[1]), int(p[2]))
                if key in targets:
                    targets[key]["score"] = float(p[3])
    return targets


def pr_curve(targets, z=0.08):
    """Precision and recall pooled over targets sorted by score (one hypothesis each)."""
    n = len(targets)
    ranked = sorted((t for t in targets.values() if math.isfinite(t["err"])),
                    key=lambda t: -t["score"])
    tp = 0
    prec, rec = [], []
    for k, t in enumerate(ranked, 1):
        tp += t["err"] <= z
        prec.append(tp / k)
        rec.append(tp / n if n else 0)
    return prec, rec


def stats(targets):
    n = len(targets)
    if n == 0:
        return None
    prec, rec = pr_curve(targets)
    f1 = max((2 * p * r / (p + r) for p, r in zip(prec, rec) if p + r > 0), default=0.0)
    secs = [t["sec"] for t in targets.values() if math.isfinite(t["sec"])]
    return {"n": n,
            "r10": sum(t["err"] <= 0.10 for t in targets.values()) / n,
            "r08": sum(t["err"] <= 0.08 for t in targets.values()) / n,
            "f1": f1,
            "ms": 1000 * statistics.median(secs) if secs else math.nan,
            "pr": (prec, rec)}


def of_object(targets, obj):
    return {k: v for k, v in targets.items() if k[2] == obj}


def run(work, out_dir, method):
    """Targets of `method` in the hocp_bench output folder out_dir (log beside it)."""
    return read_targets(out_dir + ".log", os.path.join(out_dir, method + ".csv"), method)


def fmt(x, digits=3):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def paired(targets, base):
    """Targets correct (recall_0.10) here but not in `base`, the reverse, and the two-sided
    sign-test p of that split: is the difference more than the targets' spread?"""
    wins = sum(1 for k, t in targets.items() if k in base and t["err"] <= 0.10 < base[k]["err"])
    losses = sum(1 for k, t in targets.items() if k in base and base[k]["err"] <= 0.10 < t["err"])
    n = wins + losses
    p = min(1.0, 2 * sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2 ** n) if n else 1.0
    return f"{wins} / {losses} (p {'< 0.001' if p < 0.001 else f'{p:.2f}'})"


def study_table(work, rows, paper, caption, method="ihf", base=None):
    """rows: [(label, config folder)], paper: {label: F1} (ICVL, z = 0.08); base: (folder,
    method) the rows are paired with, target by target (paired())."""
    base_targets = run(work, os.path.join(work, base[0]), base[1]) if base else None
    head = ("| " + caption + " | paper F1 (ICVL) | " +
            " | ".join(f"{OBJECT_NAMES[o]} F1_0.08 | {OBJECT_NAMES[o]} recall_0.10" for o in STUDY_OBJECTS) +
            " | both F1_0.08 | ms median |" + (" vs base: right / wrong |" if base else ""))
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    curves = {}
    for label, folder in rows:
        t = run(work, os.path.join(work, folder), method)
        cells = [label, str(paper[label]) if label in paper else "-"]
        if not t:
            lines.append("| " + " | ".join(cells + ["not run"]) + " |")
            continue
        for o in STUDY_OBJECTS:
            s = stats(of_object(t, o))
            cells += [fmt(s and s["f1"]), fmt(s and s["r10"])]
        s = stats(t)
        cells += [fmt(s["f1"]), fmt(s["ms"], 0)]
        if base:
            cells.append(paired(t, base_targets) if base_targets else "no base")
        curves[label] = {o: stats(of_object(t, o)) for o in STUDY_OBJECTS}
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines), curves


def plot_study(curves, title, path):
    fig, axes = plt.subplots(1, len(STUDY_OBJECTS), figsize=(10, 4.2), sharey=True)
    for ax, o in zip(axes, STUDY_OBJECTS):
        for label, per_obj in curves.items():
            s = per_obj.get(o)
            if s:
                prec, rec = s["pr"]
                ax.plot(rec, prec, label=f"{label} (F1 {s['f1']:.2f})")
        ax.set_title(f"{OBJECT_NAMES[o]} (obj {o})")
        ax.set_xlabel("recall (ADD/ADI <= 0.08 diameter)")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    axes[0].set_ylabel("precision")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("work")
    ap.add_argument("--figures", default=None)
    ap.add_argument("--report", default=None, help="markdown file with generated blocks to fill (doc/results.md)")
    ap.add_argument("--forests", default=None, help="the interclass forests with their training logs "
                    "(default WORK/forests)")
    a = ap.parse_args()
    work = os.path.abspath(a.work)
    figs = a.figures or os.path.join(work, "figures")
    os.makedirs(figs, exist_ok=True)
    out = ["# Tables generated by scripts/make_results.py from " + work, ""]

    # Patch size g (paper Table / Fig. on ICVL).
    g_rows = [("1/5", "study/g_1-5/bench"), ("1/4", "study/g_1-4/bench"), ("1/3", "study/g_1-3/bench"),
              ("1/2", "study/base/bench"), ("2/3", "study/g_2-3/bench"), ("3/4", "study/g_3-4/bench")]
    g_paper = {"1/5": .59, "1/4": .61, "1/3": .65, "1/2": .71, "2/3": .63, "3/4": .65}
    table, curves = study_table(work, g_rows, g_paper, "g", base=("study/base/bench", "ihf"))
    blocks = {}  # generated blocks of doc/results.md, by name
    blocks["patch_size"] = table
    out += ["## Patch size g (ihf, k = 5)", "", table, ""]
    plot_study(curves, "Patch size g: PR curves of ihf (k = 5), study protocol",
               os.path.join(figs, "results_patch_size.png"))

    nd_rows = [("80 & 128", "study/N80_d128/bench"), ("80 & 256", "study/N80_d256/bench"),
               ("80 & 512", "study/N80_d512/bench"), ("100 & 128", "study/N100_d128/bench"),
               ("100 & 256", "study/base/bench"), ("100 & 512", "study/N100_d512/bench")]
    nd_paper = {"80 & 128": .71, "80 & 256": .74, "80 & 512": .74, "100 & 128": .69,
                "100 & 256": .75, "100 & 512": .74}
    table, curves = study_table(work, nd_rows, nd_paper, "N & d", base=("study/base/bench", "ihf"))
    blocks["n_d"] = table
    out += ["## IBS resolution N and descriptor size d (ihf, k = 5)", "", table, ""]
    plot_study(curves, "N & d: PR curves of ihf (k = 5), study protocol",
               os.path.join(figs, "results_n_d.png"))

    # Iterations: k = 0 is the ihf-k0 method of the base bench.
    k_paper = {"0": .751, "1": .774, "3": .775, "5": .793}
    rows = [("0", "study/base/bench", "ihf-k0"), ("1", "options/k1", "ihf"), ("3", "options/k3", "ihf"),
            ("5", "study/base/bench", "ihf")]
    k_lines, k_curves = [], {}
    for label, folder, method in rows:
        tbl, c = study_table(work, [(label, folder)], k_paper, "k", method,
                             base=("study/base/bench", "ihf-k0"))
        k_lines.append(tbl.splitlines()[2] if len(tbl.splitlines()) > 2 else "")
        k_curves["k = " + label] = c.get(label, {})
        header = tbl.splitlines()[:2]
    blocks["iterations"] = "\n".join(header + k_lines)
    out += ["## Iterations k", ""] + header + k_lines + [""]
    plot_study(k_curves, "Iterations k: PR curves, study protocol", os.path.join(figs, "results_iterations.png"))

    # Open options of method.md, each against the base.
    opt_rows = [("base (g 1/2, paper window, counts, cumulative, psi 0.97/1.03, gate on, last, no mask, verify)",
                 "study/base/bench"),
                ("fixed window (training option)", "study/window_fixed/bench"),
                ("g 1/3 and the fixed window (training options)", "study/g_1-3_window_fixed/bench"),
                ("three training distances 0.75/1.0/1.25 m (training option)", "study/radii_3/bench"),
                ("removal from the original crop each time (fresh)", "options/fresh"),
                ("psi 0.95 / 1.05", "options/psi_095_105"),
                ("psi 0.99 / 1.01", "options/psi_099_101"),
                ("psi 0.90 / 1.10", "options/psi_090_110"),
                ("no depth gate", "options/no_depth_gate"),
                ("output the best-scoring iteration", "options/output_best"),
                ("silhouette mask", "options/silhouette"),
                ("best-scoring iteration and silhouette mask", "options/output_best_silhouette"),
                ("no verification (paper score)", "options/no_verify"),
                ("stride 4", "options/stride_4")]
    opt_rows.insert(3, ("control points with abs(w) > 1 cell left out (fast solver; training option)",
                        "study/weights_thr_1/bench"))
    table, _ = study_table(work, opt_rows, {}, "option (ihf, k = 5)", base=("study/base/bench", "ihf"))
    blocks["options"] = table
    out += ["## Open options", "", table, ""]
    # The library's defaults: the training winners' forest run with the inference winners.
    default_rows = [("paper base, k = 0", "study/base/bench", "ihf-k0"),
                    ("paper base, k = 5", "study/base/bench", "ihf"),
                    ("defaults, k = 0", "options/defaults", "ihf-k0"),
                    ("defaults, k = 5", "options/defaults", "ihf")]
    lines = []
    for label, folder, method in default_rows:
        tbl, _ = study_table(work, [(label, folder)], {}, "configuration", method,
                             base=("study/base/bench", method))
        header = tbl.splitlines()[:2]
        lines.append(tbl.splitlines()[2])
    blocks["defaults"] = "\n".join(header + lines)
    out += ["## The defaults together", "", *header, *lines, ""]
    solver_rows = [("fast (multilevel) weights at test time", "study/weights_thr_1/bench"),
                   ("exact (least-squares) weights at test time", "options/solver_exact")]
    table, _ = study_table(work, solver_rows, {}, "weight solver (ihf-k0, abs(w) <= 1 forest)", "ihf-k0",
                           base=("study/weights_thr_1/bench", "ihf-k0"))
    blocks["solver"] = table
    out += ["## Weight solver", "", table, ""]

    # Interclass: every method, all objects.
    inter = os.path.join(work, "interclass")
    # (label, bench folder, method): every method at the defaults, ihf with the silhouette
    # mask, then ihf at the paper's configuration (interclass_paper: its own forests, the
    # last iteration, no mask).
    rows = [(m, os.path.join(inter, m), m)
            for m in ["icp", "pcl-ppf", "pcl-ppf+icp", "cv-ppf", "cv-ppf+icp", "cv-ppf+pcl-icp",
                      "fpfh-sac+icp", "ihf-k0", "ihf", "ihf+icp"]]
    rows += [("ihf with the silhouette mask", os.path.join(work, "interclass_opts", "ihf_silhouette"), "ihf")]
    rows += [(m + " (paper configuration)", os.path.join(work, "interclass_paper", m), m)
             for m in ["ihf-k0", "ihf", "ihf+icp"]]
    rows = [r for r in rows if os.path.exists(os.path.join(r[1], "summary.json"))]
    if rows:
        vis = {}
        # Every row paired with ihf at the defaults, target by target (paired()).
        ihf_targets = run(work, os.path.join(inter, "ihf"), "ihf")
        head = "| method | recall_0.10 | recall_0.08 | F1_0.08 | ms median | ms p90 | " \
               "recall_0.10 visib <0.5 | 0.5-0.8 | >=0.8 | vs ihf: right / wrong |"
        lines = [head, "|" + "---|" * 10]
        per_obj = ["| method | " + " | ".join(f"{o} {OBJECT_NAMES[o]}" for o in OBJECT_NAMES) + " |",
                   "|" + "---|" * (len(OBJECT_NAMES) + 1)]
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        for label, folder, m in rows:
            s = json.load(open(os.path.join(folder, "summary.json")))["methods"][m]
            bv = s["by_visibility"]
            lines.append(f"| {label} | {fmt(s['recall_0.10'])} | {fmt(s['recall_0.08'])} | {fmt(s['f1_0.08'])} | "
                         f"{fmt(s['ms_median'], 0)} | {fmt(s['ms_p90'], 0)} | {fmt(bv['lt0.5']['recall_0.10'])} | "
                         f"{fmt(bv['0.5-0.8']['recall_0.10'])} | {fmt(bv['ge0.8']['recall_0.10'])} | "
                         + (paired(run(work, folder, m), ihf_targets) if ihf_targets and folder != os.path.join(inter, "ihf")
                            else "-") + " |")
            t = run(work, folder, m)
            cells = []
            for o in OBJECT_NAMES:
                so = stats(of_object(t, o))
                cells.append(fmt(so and so["r10"]))
            per_obj.append(f"| {label} | " + " | ".join(cells) + " |")
            st = stats(t)
            if st:
                ax.plot(st["pr"][1], st["pr"][0], label=f"{label} (F1 {st['f1']:.2f})",
                        linestyle="--" if "paper" in label else "-")
        ax.set_xlabel("recall (ADD/ADI <= 0.08 diameter)")
        ax.set_ylabel("precision")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title("LM-O dev, all eight objects")
        fig.tight_layout()
        fig.savefig(os.path.join(figs, "results_interclass.png"), dpi=90)
        plt.close(fig)
        blocks["interclass"] = "\n".join(lines)
        blocks["interclass_objects"] = "\n".join(per_obj)
        out += ["## Interclass: every method, all eight objects", "", *lines, "",
                "Per object, recall_0.10:", "", *per_obj, ""]

    cost = training_cost(a.forests or os.path.join(work, "forests"))
    if cost:
        blocks["training_cost"] = cost
        out += ["## Training cost per object", "", cost, ""]

    milk = os.path.join(work, "milk", "milk_results.md")
    if os.path.exists(milk):
        blocks["milk"] = open(milk).read().strip()
        out += ["## Real scan (pcl_milk)", "", open(milk).read(), ""]

    path = os.path.join(work, "results_tables.md")
    with open(path + ".tmp", "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(path + ".tmp", path)
    print("wrote", path, "and", figs + "/results_*.png")
    if a.report:
        fill_report(a.report, blocks)


def training_cost(forests):
    """Time, peak memory and file size of each forest, from the /usr/bin/time -v output in the
    training log beside it (obj_XXXXXX.ihf.log); None when no forest has a log."""
    cells = {}
    for o in OBJECT_NAMES:
        f = os.path.join(forests, f"obj_{o:06d}.ihf")
        if not (os.path.exists(f) and os.path.exists(f + ".log")):
            continue
        log = open(f + ".log", errors="replace").read()
        wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([0-9:.]+)", log)
        rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", log)
        sec = None
        if wall:
            sec = 0.0
            for part in wall.group(1).split(":"):
                sec = 60 * sec + float(part)
        cells[o] = (fmt(sec / 60, 1) if sec is not None else "-", fmt(int(rss.group(1)) / 1e6, 1) if rss else "-",
                    fmt(os.path.getsize(f) / 1e6, 1))
    if not cells:
        return None
    objs = sorted(cells)
    lines = ["| object | " + " | ".join(f"{o} {OBJECT_NAMES[o]}" for o in objs) + " |",
             "|" + "---|" * (len(objs) + 1)]
    for k, name in enumerate(["time (min)", "peak (GB)", "file (MB)"]):
        lines.append(f"| {name} | " + " | ".join(cells[o][k] for o in objs) + " |")
    return "\n".join(lines)


def fill_report(path, blocks):
    """Replaces each <!-- BEGIN generated:NAME --> ... <!-- END generated:NAME --> block of
    the report with the table of that name (blocks without data are left as they are)."""
    text = open(path).read()
    for name, body in blocks.items():
        pat = re.compile(r"(<!-- BEGIN generated:%s -->\n).*?(<!-- END generated:%s -->)" % (name, name), re.S)
        text, n = pat.subn(lambda m: m.group(1) + body + "\n" + m.group(2), text)
        if n == 0:
            print(f"note: {path} has no block generated:{name}")
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)
    print("filled", path)


if __name__ == "__main__":
    sys.exit(main())
