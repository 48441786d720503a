#!/usr/bin/env python3
"""Tables and figures of doc/results.md from the outputs of scripts/experiments.sh.

    python3 scripts/make_results.py WORK_DIR [--figures DIR] [--report doc/results.md] [--only a,b]

Reads the full-precision records (records.jsonl, run.json) of every hocp_bench output under
WORK_DIR and computes every figure with the definitions of hocp_bench's summary.json
(scripts/bench_records.py, tested against it). Writes WORK_DIR/results_tables.md, the
figures results_*.png into --figures (default WORK_DIR/figures) and, with --report, the
generated blocks of the report that WORK_DIR has data for (with --only, only the blocks named:
a WORK_DIR that holds some runs only fills their blocks). Study and option tables use the tune
frames (image id < 300), the headline tables the check frames; each table says which.
"""
import argparse
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_records as br  # noqa: E402

OBJECT_NAMES = {1: "ape", 5: "can", 6: "cat", 8: "driller", 9: "duck", 10: "eggbox",
                11: "glue", 12: "holepuncher"}
STUDY_OBJECTS = [1, 8]


def records(folder, method, half):
    """The records of `method` in a hocp_bench output folder on the tune or check frames
    ({} when the folder has no records)."""
    if not os.path.exists(os.path.join(folder, "records.jsonl")):
        return []
    _, by_method = br.load(folder)
    return br.frames(by_method.get(method, []), half)


def stats(recs, top_k=1):
    """Recall, F1 (and its PR curve), median time of a set of records (None if empty)."""
    if not recs:
        return None
    points, f1 = br.pr_curve(recs, top_k)
    return {"n": len(recs),
            "r10": sum(br.correct(r, 0.10) for r in recs) / len(recs),
            "r08": sum(br.correct(r, 0.08) for r in recs) / len(recs),
            "f1": f1,
            "ms": br.percentile([1000 * r["seconds"] for r in recs], 50),
            "ms90": br.percentile([1000 * r["seconds"] for r in recs], 90),
            "pr": ([p for _, p, _ in points], [r for _, _, r in points])}


def of_object(recs, obj):
    return [r for r in recs if r["obj_id"] == obj]


def run(work, folder, method, half="tune"):
    """Records of `method` in the bench folder (the study and option benches: tune frames)."""
    return records(folder, method, half)


def fmt(x, digits=3):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def paired(recs, base):
    """Targets correct (recall_0.10) here but not in `base`, the reverse, and the two-sided
    sign-test p of that split: is the difference more than the targets' spread?"""
    wins, losses, p = br.paired(recs, base)
    return f"{wins} / {losses} (p {'< 0.001' if p < 0.001 else f'{p:.3f}' if p < 0.01 else f'{p:.2f}'})"


def study_table(work, rows, paper, caption, method="ihf", base=None):
    """rows: [(label, config folder)], paper: {label: F1} (ICVL, z = 0.08); base: (folder,
    method) the rows are paired with, target by target (paired())."""
    base_targets = run(work, os.path.join(work, base[0]), base[1]) if base else None
    head = ("| " + caption + " | paper F1 (ICVL) | " +
            " | ".join(f"{OBJECT_NAMES[o]} F1_0.08 | {OBJECT_NAMES[o]} recall_0.10" for o in STUDY_OBJECTS) +
            " | both F1_0.08 |" + (" vs base: right / wrong |" if base else ""))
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
        cells += [fmt(s["f1"])]
        if base:
            cells.append(paired(t, base_targets) if base_targets else "no base")
        curves[label] = {o: stats(of_object(t, o)) for o in STUDY_OBJECTS}
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines), curves


def plot_study(curves, title, path):
    if not any(curves.values()):
        return  # no data: keep the figure there is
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
    ap.add_argument("--only", default=None, help="comma-separated block names: fill only these blocks of "
                    "--report (the others are left as they are even where WORK has data for them)")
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
    blocks = {}  # generated blocks of doc/results.md, by name (only those with data)
    if curves:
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
    if curves:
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
    if any(k_curves.values()):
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
    table, curves = study_table(work, opt_rows, {}, "option (ihf, k = 5)", base=("study/base/bench", "ihf"))
    if curves:
        blocks["options"] = table
    out += ["## Open options", "", table, ""]
    # The library's defaults: the training winners' forest run with the inference winners.
    default_rows = [("paper base, k = 0", "study/base/bench", "ihf-k0"),
                    ("paper base, k = 5", "study/base/bench", "ihf"),
                    ("defaults, k = 0", "options/defaults", "ihf-k0"),
                    ("defaults, k = 5", "options/defaults", "ihf")]
    lines, any_data = [], False
    for label, folder, method in default_rows:
        tbl, c = study_table(work, [(label, folder)], {}, "configuration", method,
                             base=("study/base/bench", method))
        any_data = any_data or bool(c)
        header = tbl.splitlines()[:2]
        lines.append(tbl.splitlines()[2])
    if any_data:
        blocks["defaults"] = "\n".join(header + lines)
    out += ["## The defaults together", "", *header, *lines, ""]
    solver_rows = [("fast (multilevel) weights at test time", "study/weights_thr_1/bench"),
                   ("exact (least-squares) weights at test time", "options/solver_exact")]
    table, curves = study_table(work, solver_rows, {}, "weight solver (ihf-k0, abs(w) <= 1 forest)", "ihf-k0",
                                base=("study/weights_thr_1/bench", "ihf-k0"))
    if curves:
        blocks["solver"] = table
    out += ["## Weight solver", "", table, ""]

    # The headline: every method on the check frames, from one interleaved run.
    check = os.path.join(work, "check")
    if os.path.exists(os.path.join(check, "records.jsonl")):
        tables, figure = headline(check)
        blocks.update(tables)
        for name, body in tables.items():
            out += [f"## {name}", "", body, ""]
        figure(os.path.join(figs, "results_check.png"))
    # The whole baseline list on one shard of the check targets (the headline has fewer).
    shard = os.path.join(work, "check_all_methods")
    if os.path.exists(os.path.join(shard, "records.jsonl")):
        blocks["check_all_methods"] = run_line(shard) + "\n\n" + method_table(shard, "check")
        blocks["check_preparation"] = preparation_table(shard)  # every method's, not only the headline's
        out += ["## Every method on one shard of the check targets", "", blocks["check_all_methods"], ""]
    stages = os.path.join(work, "check_stages")
    if os.path.exists(os.path.join(stages, "records.jsonl")):
        blocks["check_stages"] = run_line(stages) + "\n\n" + stage_table(stages, "check")
        out += ["## Where the time goes (check frames)", "", blocks["check_stages"], ""]
    # The plain scene (no distractors): the headline methods, and the fair PPF on one shard.
    plain = os.path.join(work, "check_plain")
    if os.path.exists(os.path.join(plain, "records.jsonl")):
        blocks["check_plain"] = run_line(plain) + "\n\n" + method_table(
            plain, "check", pair_with=("ihf", "pcl-ppf+icp", "pcl-ppf+icp:cap=400:rot=30"))
        out += ["## The plain scene (no distractors), check frames", "", blocks["check_plain"], ""]
    run_block(work, "check_plain_ppf_s0", "check", ("ihf", "pcl-ppf+icp"),
              "The plain scene, the fair pcl-ppf+icp on shard 0 of 4 (check frames)", blocks, out)
    # The training defaults (g 1/3, the fixed window) against the paper's (g 1/2, its
    # window) on the tune frames: all objects, and on ape and driller each change alone.
    paper = "ihf:forests=" + os.path.join(work, "forests_paper")
    run_block(work, "tune_paper_forests", "tune", ("ihf", paper),
              "The training defaults against the paper's, tune frames", blocks, out)
    run_block(work, "tune_g_window", "tune", ("ihf", paper),
              "g and the window one at a time, ape and driller, tune frames", blocks, out)
    # The paper's farthest-member r_max against the fixed one (issue 17), ape and driller:
    # chosen on the tune frames, reported on the check frames.
    farthest = "ihf:forests=" + os.path.join(work, "forests_farthest")
    for half in ("tune", "check"):
        run_block(work, f"{half}_farthest", half, ("ihf", farthest),
                  f"The farthest-member r_max, ape and driller, {half} frames", blocks, out)
    # The paper's configuration (its forests: g 1/2, the paper window; its inference) and our
    # additions one at a time, beside ihf on the default forests (check frames, one run).
    paper_forests = os.path.join(work, "check_paper_forests")
    if os.path.exists(os.path.join(paper_forests, "records.jsonl")):
        _, by_method = br.load(paper_forests)
        blocks["check_paper_forests"] = run_line(paper_forests) + "\n\n" + method_table(
            paper_forests, "check", pair_with=("ihf",) + tuple(m for m in by_method if is_paper_row(m)))
        out += ["## The paper's forests and inference, and our additions (check frames)", "",
                blocks["check_paper_forests"], ""]
    cost = training_cost(os.path.join(work, "forests_paper"))
    if cost:
        blocks["training_cost_paper"] = cost
        out += ["## Training cost per object, the paper's configuration forests", "", cost, ""]
    # The paper's inference and our additions one by one, on both halves (one run each).
    for name, half in (("tune_paper_rows", "tune"), ("check_paper_rows", "check")):
        folder = os.path.join(work, name)
        if os.path.exists(os.path.join(folder, "records.jsonl")):
            blocks[name] = run_line(folder) + "\n\n" + method_table(folder, half, pair_with=("ihf",))
            out += [f"## The paper's inference and our additions ({half} frames)", "", blocks[name], ""]
    # Larger pools on the tune frames, and where the low-visibility failures lie.
    tune_pool = os.path.join(work, "tune_pool_size")
    if os.path.exists(os.path.join(tune_pool, "records.jsonl")):
        _, by_method = br.load(tune_pool)
        blocks["tune_pool_size"] = (run_line(tune_pool) + "\n\n" + method_table(tune_pool, "tune", pair_with=("ihf+refine",))
                                    + "\n\n" + low_visibility_table(tune_pool, "tune", list(by_method)))
        out += ["## ihf+refine with larger pools (tune frames)", "", blocks["tune_pool_size"], ""]
    # The pool refinement's settings (tune frames).
    run_block(work, "tune_refine", "tune", ("ihf+refine", "ihf+icp"), "ihf+refine settings (tune frames)", blocks, out)
    tune_ihf = os.path.join(work, "tune_ihf_options")
    if os.path.exists(os.path.join(tune_ihf, "records.jsonl")):
        blocks["tune_ihf_options"] = method_table(tune_ihf, "tune", pair_with=("ihf",))
        out += ["## ihf inference options (tune frames, default forests)", "", blocks["tune_ihf_options"], ""]
    rot = os.path.join(work, "tune_ppf_rot")
    if os.path.exists(os.path.join(rot, "records.jsonl")):
        blocks["tune_ppf_rot"] = method_table(rot, "tune", pair_with=("pcl-ppf+icp:rot=30",))
        out += ["## pcl-ppf rotation clustering threshold (tune frames)", "", blocks["tune_ppf_rot"], ""]

    # Training on clutter (issue 15): chosen on the tune frames, reported on the check frames.
    for name, half in (("tune_clutter_cat", "tune"), ("tune_clutter", "tune"), ("check_clutter", "check")):
        folder = os.path.join(work, name)
        if os.path.exists(os.path.join(folder, "records.jsonl")):
            blocks[name] = clutter_tables(folder, half)
            out += [f"## Training on clutter ({half} frames)", "", blocks[name], ""]
            # Against the headline's fair PPF baseline on the same check targets.
            if half == "check" and os.path.exists(os.path.join(check, "records.jsonl")):
                versus = against_other_run(folder, check, "pcl-ppf+icp", half)
                if versus:
                    blocks["check_clutter_vs_ppf"] = versus
                    out += ["## Training on clutter against pcl-ppf+icp (check frames)", "", versus, ""]
    run_block(work, "check_ppf_ratio", "check", ("ihf",), "ihf against the fair PPF baselines' time (check frames)",
              blocks, out)
    run_block(work, "tune_speed", "tune", ("ihf", "ihf+refine"), "Options that trade time (tune frames)", blocks, out)
    # Depth seeds (issue 14): chosen on the tune frames, reported on the check frames.
    for name in ("tune_depth_seeds_count", "tune_depth_seeds", "tune_depth_seeds_cost"):
        folder = os.path.join(work, name)
        if os.path.exists(os.path.join(folder, "records.jsonl")):
            _, by_method = br.load(folder)
            first = br.load(folder)[0]["methods"][0]  # the pool without seeds, whatever its name
            blocks[name] = (run_line(folder) + "\n\n" + method_table(folder, "tune", pair_with=(first,))
                            + "\n\n" + low_visibility_table(folder, "tune", list(by_method)))
            out += [f"## Depth seeds ({name}, tune frames)", "", blocks[name], ""]
    # The seeds held back until the refined pool scores low (IhfOptions::seed_below).
    below = os.path.join(work, "tune_seed_below")
    if os.path.exists(os.path.join(below, "records.jsonl")):
        blocks["tune_seed_below"] = (run_line(below) + "\n\n" +
                                     method_table(below, "tune", pair_with=(br.load(below)[0]["methods"][1],)) +
                                     "\n\n" +
                                     seeded_share_table(below))
        out += ["## Depth seeds held back (tune frames)", "", blocks["tune_seed_below"], ""]
    final = os.path.join(work, "check_seed_below")
    if os.path.exists(os.path.join(final, "records.jsonl")):
        blocks["check_seed_below"] = (run_line(final) + "\n\n" +
                                      method_table(final, "check", pair_with=("ihf+refine:depth_seeds=0",)) + "\n\n" +
                                      seeded_share_table(final) + "\n\n" + stage_table(final, "check"))
        out += ["## Depth seeds held back (check frames)", "", blocks["check_seed_below"], ""]
        versus = against_other_run(final, os.path.join(work, "check_depth_seeds"), "pcl-ppf+icp", "check")
        if versus:
            blocks["check_seed_below_vs_ppf"] = versus
            out += ["## Depth seeds held back, against pcl-ppf+icp (check frames)", "", versus, ""]
    seeds = os.path.join(work, "check_depth_seeds")
    if os.path.exists(os.path.join(seeds, "records.jsonl")):
        _, by_method = br.load(seeds)
        blocks["check_depth_seeds"] = (run_line(seeds) + "\n\n" +
                                       method_table(seeds, "check", pair_with=("ihf+refine:depth_seeds=0", "pcl-ppf+icp")))
        blocks["check_depth_seeds_objects"] = object_table(seeds, "check")
        blocks["check_depth_seeds_low_visibility"] = low_visibility_table(seeds, "check", list(by_method))
        blocks["check_depth_seeds_stages"] = stage_table(seeds, "check")
        _, figure = headline(seeds)
        figure(os.path.join(figs, "results_depth_seeds_check.png"))
        quiet = os.path.join(work, "check_depth_seeds_quiet")  # the ihf methods alone, one job
        if os.path.exists(os.path.join(quiet, "records.jsonl")):
            blocks["check_depth_seeds_quiet"] = (run_line(quiet) + "\n\n" +
                                                 method_table(quiet, "check", pair_with=("ihf+refine:depth_seeds=0",))
                                                 + "\n\n" + stage_table(quiet, "check"))
            out += ["## Depth seeds, the ihf methods on a quiet machine (check frames)", "",
                    blocks["check_depth_seeds_quiet"], ""]
        out += ["## Depth seeds against PPF (check frames)", "", blocks["check_depth_seeds"], "",
                blocks["check_depth_seeds_objects"], "", blocks["check_depth_seeds_low_visibility"], "",
                blocks["check_depth_seeds_stages"], ""]
    # The refinement iterations held back until iteration 0's refined pool scores low
    # (IhfOptions::iterate_below): chosen on the tune frames, reported on the check frames,
    # quiet (the ihf methods, one job) and against the fair PPF (2 jobs).
    held = os.path.join(work, "tune_iterate_below")
    if os.path.exists(os.path.join(held, "records.jsonl")):
        blocks["tune_iterate_below"] = (run_line(held) + "\n\n" +
                                        method_table(held, "tune", pair_with=("ihf+refine:iterate_below=0",)) +
                                        "\n\n" + iterated_share_table(held, "tune"))
        out += ["## Iterations held back (tune frames)", "", blocks["tune_iterate_below"], ""]
    more = os.path.join(work, "tune_more_seeds")  # more seeds for the low-scoring targets
    if os.path.exists(os.path.join(more, "records.jsonl")):
        _, by_method = br.load(more)
        blocks["tune_more_seeds"] = (run_line(more) + "\n\n" + method_table(more, "tune", pair_with=("ihf+refine",)) +
                                     "\n\n" + low_visibility_table(more, "tune", list(by_method)))
        out += ["## More depth seeds, held back (tune frames)", "", blocks["tune_more_seeds"], ""]
    quiet = os.path.join(work, "check_iterate_below_quiet")
    if os.path.exists(os.path.join(quiet, "records.jsonl")):
        blocks["check_iterate_below_quiet"] = (run_line(quiet) + "\n\n" +
                                               method_table(quiet, "check", pair_with=("ihf+refine:iterate_below=0",)) +
                                               "\n\n" + iterated_share_table(quiet, "check") + "\n\n" +
                                               stage_table(quiet, "check"))
        out += ["## Iterations held back, the ihf methods on a quiet machine (check frames)", "",
                blocks["check_iterate_below_quiet"], ""]
    versus_ppf_block(work, "check_iterate_below", ("ihf+refine:iterate_below=0", "pcl-ppf+icp"),
                     "Iterations held back, against PPF (check frames)", figs, blocks, out)
    # What the box says of the object's extent, in the pool's score
    # (OcclusionScoreOptions::box_margin): chosen on the tune frames against the score before
    # (box_margin=-1), reported on the check frames against it and the fair PPF.
    run_block(work, "tune_box_fit", "tune", ("ihf+refine:box_margin=-1",),
              "The box's extent in the score (tune frames)", blocks, out, low_visibility=True)
    run_block(work, "tune_box_fit_seeds", "tune", ("ihf+refine",),  # with it, more seeds or thresholds
              "The box's extent in the score, with more seeds (tune frames)", blocks, out)
    run_block(work, "check_box_fit_quiet", "check", ("ihf+refine:box_margin=-1",),  # the ihf methods, one job
              "The box's extent in the score, the ihf methods on a quiet machine (check frames)", blocks, out)
    versus_ppf_block(work, "check_box_fit", ("ihf+refine:box_margin=-1", "pcl-ppf+icp"),
                     "The box's extent in the score, against PPF (check frames)", figs, blocks, out)
    # Tilted starts for a pool that still fits badly (PoolOptions::tilt_below): chosen on the
    # tune frames against tilt_below=0, reported on the check frames against it, the
    # default before the box's extent and the fair PPF.
    run_block(work, "tune_tilts", "tune", ("ihf+refine:tilt_below=0",), "Tilted starts (tune frames)", blocks, out,
              objects=True)
    run_block(work, "check_tilts_quiet", "check", ("ihf+refine:tilt_below=0",),  # the ihf methods, one job
              "Tilted starts, the ihf methods on a quiet machine (check frames)", blocks, out)
    versus_ppf_block(work, "check_tilts", ("ihf+refine:tilt_below=0:box_margin=-1", "pcl-ppf+icp"),
                     "Tilted starts, against PPF (check frames)", figs, blocks, out)
    # Box-fitted starts for a pool that still fits badly (PoolOptions::box_below): chosen on
    # the tune frames against box_below=0, reported on the check frames against it and the
    # fair PPF.
    run_block(work, "tune_box_starts", "tune", ("ihf+refine:box_below=0",), "Box-fitted starts (tune frames)", blocks,
              out, low_visibility=True, objects=True)
    run_block(work, "check_box_starts_quiet", "check", ("ihf+refine:box_below=0",),  # the ihf methods, one job
              "Box-fitted starts, the ihf methods on a quiet machine (check frames)", blocks, out)
    versus_ppf_block(work, "check_box_starts", ("ihf+refine:box_below=0", "pcl-ppf+icp"),
                     "Box-fitted starts, against PPF (check frames)", figs, blocks, out)
    # Every method at today's defaults in one interleaved run (issue 14's "done when").
    versus_ppf_block(work, "check_box_starts_all", ("ihf+refine", "pcl-ppf+icp"),
                     "Every method at today's defaults (check frames)", figs, blocks, out)
    speed_before, speed_after = os.path.join(work, "speed_base"), os.path.join(work, "speed_new")
    if all(os.path.exists(os.path.join(d, "records.jsonl")) for d in (speed_before, speed_after)):
        blocks["check_speed"] = (run_line(speed_before) + "\n\n" + run_line(speed_after) + "\n\n" +
                                 speed_tables(speed_before, speed_after, "check"))
        out += ["## The forest pass made faster (issue 16), check frames", "", blocks["check_speed"], ""]
    # The vectorised mean shift (not exact): against the exact build on the check frames,
    # and on the tune frames against tune_speed's rows of the same methods.
    # (speed_exact: the exact build run again just before speed_ms, when present.)
    speed_ms, tune_ms = os.path.join(work, "speed_ms"), os.path.join(work, "tune_ms")
    exact = os.path.join(work, "speed_exact")
    exact = exact if os.path.exists(os.path.join(exact, "records.jsonl")) else speed_after
    if all(os.path.exists(os.path.join(d, "records.jsonl")) for d in (exact, speed_ms)):
        blocks["check_speed_ms"] = (run_line(exact) + "\n\n" + run_line(speed_ms) + "\n\n" +
                                    speed_tables(exact, speed_ms, "check"))
        out += ["## The vectorised mean shift, check frames", "", blocks["check_speed_ms"], ""]
    if all(os.path.exists(os.path.join(d, "records.jsonl")) for d in (os.path.join(work, "tune_speed"), tune_ms)):
        blocks["tune_speed_ms"] = run_line(tune_ms) + "\n\n" + speed_tables(os.path.join(work, "tune_speed"), tune_ms,
                                                                             "tune").split("\n\n")[0]
        out += ["## The vectorised mean shift, tune frames", "", blocks["tune_speed_ms"], ""]
    # estimate() as named stages (issue 17): the build before it against the build after it,
    # alternating, twice each (refactor_before_N / refactor_after_N, N = 1, 2); the first
    # round is the table, the second is its repeat (times move with the machine, poses not).
    for n in (1, 2):
        before, after = (os.path.join(work, f"refactor_{w}_{n}") for w in ("before", "after"))
        if all(os.path.exists(os.path.join(d, "records.jsonl")) for d in (before, after)):
            blocks[f"check_speed_refactor_{n}"] = (run_line(before) + "\n\n" + run_line(after) + "\n\n" +
                                                   speed_tables(before, after, "check"))
            out += [f"## estimate() as named stages, round {n}, check frames", "",
                    blocks[f"check_speed_refactor_{n}"], ""]
    # The default forests trained again one at a time (issue 16's training target).
    cost = training_cost(os.path.join(work, "forests_retrained"))
    if cost:
        blocks["training_cost_retrained"] = cost
        out += ["## Training cost per object, the default forests trained again", "", cost, ""]
    for name in ("bg", "occ_all", "bg_all", "bgm"):
        cost = training_cost(os.path.join(work, "forests_clutter", name))
        if cost:
            blocks[f"training_cost_{name}"] = cost
            out += [f"## Training cost per object, clutter forests '{name}'", "", cost, ""]

    cost = training_cost(a.forests or os.path.join(work, "forests"))
    if cost:
        blocks["training_cost"] = cost
        out += ["## Training cost per object", "", cost, ""]

    # The localization task (issue 19): doc/detection.md's blocks.
    folder = os.path.join(work, "check_localization")
    if os.path.exists(os.path.join(folder, "records.jsonl")):
        blocks["check_localization"] = (run_line(folder) + "\n\n" +
                                        method_table(folder, "check", pair_with=("detect",), reference="detect"))
        blocks["check_localization_objects"] = object_table(folder, "check")
        out += ["## The localization task, check frames", "", blocks["check_localization"], "",
                blocks["check_localization_objects"], ""]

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
        if a.only:
            only = [n for n in a.only.split(",") if n]
            for n in only:
                if n not in blocks:
                    print(f"note: no data in {work} for block generated:{n}; left as it is")
            blocks = {n: b for n, b in blocks.items() if n in only}
        fill_report(a.report, blocks)


PAPER_INFERENCE = {"output_best": "0", "verify": "0", "depth_gate": "0", "ray_correction": "0"}


def is_paper_row(method):
    """ihf with the paper's inference (the last iteration, no verification, no depth gate, no
    ray correction) on forests of another folder (forests=DIR): the paper's method, the row
    its configuration's others are paired with."""
    name, *settings = method.split(":")
    options = dict(s.split("=", 1) for s in settings if "=" in s)
    return (name == "ihf" and "forests" in options
            and all(options.get(k) == v for k, v in PAPER_INFERENCE.items())
            and set(options) == set(PAPER_INFERENCE) | {"forests"})


def run_block(work, name, half, pair_with, title, blocks, out, low_visibility=False, objects=False):
    """The run WORK/name, if it ran: how it ran and its method table (paired with
    `pair_with`), then, if asked, its below-half-visibility and per-object tables, as the
    report's block `name` and a section `title` of the tables file."""
    folder = os.path.join(work, name)
    if os.path.exists(os.path.join(folder, "records.jsonl")):
        parts = [run_line(folder), method_table(folder, half, pair_with=pair_with)]
        if low_visibility:
            parts.append(low_visibility_table(folder, half, list(br.load(folder)[1])))
        if objects:
            parts.append(object_table(folder, half))
        blocks[name] = "\n\n".join(parts)
        out += [f"## {title}", "", blocks[name], ""]


def versus_ppf_block(work, name, pair_with, title, figs, blocks, out):
    """The check-frame run WORK/name against the fair PPF, if it ran: how it ran and its method
    table (paired with `pair_with`) as block `name`, its per-object, below-half-visibility
    and stage tables as `name`_objects, _low_visibility and _stages, and its PR curves as
    FIGS/results_<stem>_check.png, the stem being the name without its check_ prefix."""
    folder = os.path.join(work, name)
    if not os.path.exists(os.path.join(folder, "records.jsonl")):
        return
    _, by_method = br.load(folder)
    blocks[name] = run_line(folder) + "\n\n" + method_table(folder, "check", pair_with=pair_with)
    blocks[name + "_objects"] = object_table(folder, "check")
    blocks[name + "_low_visibility"] = low_visibility_table(folder, "check", list(by_method))
    blocks[name + "_stages"] = stage_table(folder, "check")
    _, figure = headline(folder)
    stem = name[len("check_"):] if name.startswith("check_") else name
    figure(os.path.join(figs, f"results_{stem}_check.png"))
    out += [f"## {title}", ""] + [x for part in ("", "_objects", "_low_visibility", "_stages")
                                  for x in (blocks[name + part], "")]


def run_line(folder):
    """How a run was made, in one paragraph: jobs, load, time, shards, builds, targets."""
    run_info, by_method = br.load(folder)
    load = run_info["load"]
    n = max(len(v) for v in by_method.values())
    shard = run_info["shard"]
    part = (f" Shard {shard[0]} of {shard[1]}: {n} of the {run_info['targets_total']} targets (every "
            f"{shard[1]}th of the list)." if shard[1] > 1 else "")
    builds = run_info.get("builds") or []
    return (f"One run, {run_info['jobs']} job(s) on {run_info['cpus']} CPUs, "
            f"{run_info['wall_seconds'] / 60:.0f} min; 1-minute load {load['start']:.1f} at the "
            f"start, {load['mean']:.1f} mean, {load['max']:.1f} max.{part} Targets: "
            f"{run_info['selection']}." + (f" Build: {', '.join(builds)}." if builds else "")
            + f" Command: `{run_info['command']}`")


def method_table(folder, half, pair_with=("ihf", "pcl-ppf+icp"), keep=None, reference=None):
    """One row per method of an interleaved run: recall, F1, times and the median per-target
    time ratio against the run's reference (or `reference`), recall per visibility bin, and
    paired right / wrong counts against the `pair_with` methods."""
    run_info, by_method = br.load(folder)
    recs = {m: br.frames(v, half) for m, v in by_method.items() if keep is None or keep(v)}
    reference = reference or run_info["time_reference"]
    ref = recs.get(reference) if reference else None
    pairs = [m for m in (pair_with or []) if m in recs]
    head = ("| method | targets | recall_0.10 | recall_0.08 | F1_0.08 | ms median | ms p90 | "
            + (f"time / {reference} (median) | " if ref else "")
            + "recall_0.10 visib <0.5 | 0.5-0.8 | >=0.8 |"
            + "".join(f" vs {m}: right / wrong |" for m in pairs))
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    k = run_info["pr_top_k"]
    for m, r in recs.items():
        s = stats(r, k)
        if not s:
            continue
        vis = {b: stats([x for x in r if br.visibility_bin(x["visib_fract"]) == b], k) for b in br.VISIBILITY_BINS}
        cells = [m, str(s["n"]), fmt(s["r10"]), fmt(s["r08"]), fmt(s["f1"]), fmt(s["ms"], 0), fmt(s["ms90"], 0)]
        if ref:
            cells.append(fmt(br.time_ratio_median(r, ref), 2))
        cells += [fmt(vis[b] and vis[b]["r10"]) for b in br.VISIBILITY_BINS]
        cells += ["-" if m == p else paired(r, recs[p]) for p in pairs]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def stage_table(folder, half):
    """Where each method's time goes, from the records' "stages" (methods that report them):
    per stage its median and mean over the targets and its share of the mean total; the
    rest of the total is what no stage claims."""
    _, by_method = br.load(folder)
    lines = ["| method | stage | ms median | ms mean | share of the mean total |", "|---|---|---|---|---|"]
    for m, v in by_method.items():
        recs = [r for r in br.frames(v, half) if r.get("stages")]
        if not recs:
            continue
        names = [st[0] for st in recs[0]["stages"]]
        for r in recs:
            names += [st[0] for st in r["stages"] if st[0] not in names]  # (a stage only some targets reach)
        totals = [1000 * r["seconds"] for r in recs]
        mean_total = sum(totals) / len(totals)
        claimed = [0.0] * len(recs)
        for name in names:
            ms = [1000 * dict((st[0], st[1]) for st in r["stages"]).get(name, 0.0) for r in recs]
            claimed = [c + x for c, x in zip(claimed, ms)]
            lines.append(f"| {m} | {name} | {fmt(br.percentile(ms, 50), 1)} | {fmt(sum(ms) / len(ms), 1)} | "
                         f"{fmt(sum(ms) / len(ms) / mean_total, 2)} |")
        rest = [t - c for t, c in zip(totals, claimed)]
        lines.append(f"| {m} | (no stage) | {fmt(br.percentile(rest, 50), 1)} | {fmt(sum(rest) / len(rest), 1)} | "
                     f"{fmt(sum(rest) / len(rest) / mean_total, 2)} |")
        lines.append(f"| {m} | **total** ({len(recs)} targets) | {fmt(br.percentile(totals, 50), 1)} | "
                     f"{fmt(mean_total, 1)} | 1.00 |")
    return "\n".join(lines)


def seeded_share_table(folder):
    """Per method: on how many targets the depth seeds were voted (a "depth seeds" stage
    above zero in the records), and the median per-target time against the pool without
    seeds (the run's `ihf+refine:depth_seeds=0`) where it ran."""
    _, by_method = br.load(folder)
    base = by_method.get("ihf+refine:depth_seeds=0")
    lines = ["| method | targets seeded | time / ihf+refine:depth_seeds=0 (median) |", "|---|---|---|"]
    for m, recs in by_method.items():
        seeded = sum(1 for r in recs if dict((st[0], st[1]) for st in r.get("stages") or []).get("depth seeds", 0) > 0)
        ratio = fmt(br.time_ratio_median(recs, base), 2) if base else "-"
        lines.append(f"| {m} | {seeded} of {len(recs)} | {ratio} |")
    return "\n".join(lines)


def iterated_share_table(folder, half, base="ihf+refine:iterate_below=0", gate="ihf+refine:iterations=0:depth_seeds=0"):
    """Per method: on how many targets the refinement iterations ran (a "clutter removal"
    stage above zero: it runs before every iteration after the first), the median per-target
    time against `base` (every iteration on every target), and the poses equal to `base`'s
    bit for bit. With the run's `gate` method (iteration 0's refined pool, no seeds), also how
    many targets its score puts below 0.5 / 0.6 / 0.7 / 0.8."""
    _, by_method = br.load(folder)
    ref = br.frames(by_method.get(base, []), half)
    ref_pose = {r["index"]: r["pose"] for r in ref}
    lines = [f"| method | targets iterated | time / {base} (median) | poses equal to {base}'s |", "|---|---|---|---|"]
    for m, v in by_method.items():
        recs = br.frames(v, half)
        iterated = sum(1 for r in recs
                       if dict((st[0], st[1]) for st in r.get("stages") or []).get("clutter removal", 0) > 0)
        ratio = fmt(br.time_ratio_median(recs, ref), 2) if ref else "-"
        same = sum(1 for r in recs if ref_pose.get(r["index"]) == r["pose"])
        lines.append(f"| {m} | {iterated} of {len(recs)} | {ratio} | {same} of {len(recs)} |")
    scores = [r["score"] if r["ok"] else 0.0 for r in br.frames(by_method.get(gate, []), half)]
    if scores:
        lines += ["", f"| {gate}: score below | 0.5 | 0.6 | 0.7 | 0.8 |", "|---|---|---|---|---|",
                  f"| targets (of {len(scores)}) | " + " | ".join(str(sum(x < t for x in scores))
                                                           for t in (0.5, 0.6, 0.7, 0.8)) + " |"]
    return "\n".join(lines)


def low_visibility_table(folder, half, methods):
    """The targets below 0.5 visibility, per method: how many are right, how many have a right
    pose among the method's hypotheses (for ihf+refine: its refined pool), and where the wrong
    output poses lie: how many are more than half a diameter in front of the truth along the
    camera's z (on the occluder), and the median of that offset in diameters."""
    _, by_method = br.load(folder)
    lines = ["| method | targets visib < 0.5 | right (recall_0.10) | a right pose among the hypotheses | "
             "wrong ones > 0.5 d in front of the truth | median z offset of the wrong ones (d) |",
             "|---|---|---|---|---|---|"]
    for m in methods:
        recs = [r for r in br.frames(by_method.get(m, []), half) if r["visib_fract"] < 0.5]
        if not recs:
            continue
        right = [r for r in recs if br.correct(r, 0.10)]
        in_pool = sum(any(h["error_m"] is not None and h["error_m"] <= 0.10 * r["diameter"] for h in r["hypotheses"])
                      for r in recs)
        wrong = [r for r in recs if not br.correct(r, 0.10) and r["ok"]]
        dz = [(r["pose"][11] - r["gt_pose"][11]) / r["diameter"] for r in wrong]  # row-major: [11] = t_z
        lines.append(f"| {m} | {len(recs)} | {len(right)} | {in_pool} | {sum(z < -0.5 for z in dz)} of {len(wrong)} | "
                     f"{fmt(br.percentile(dz, 50), 2)} |")
    return "\n".join(lines)


def translation_failure(r):
    """The pose's translation is more than 0.2 of the diameter from the truth's (the centre
    votes landed elsewhere: a neighbour, the occluder), or the method gave no pose."""
    if not r["ok"]:
        return True
    d = [r["pose"][i] - r["gt_pose"][i] for i in (3, 7, 11)]  # row-major 4x4: the translation
    return math.sqrt(sum(x * x for x in d)) > 0.2 * r["diameter"]


def object_table(folder, half, methods=None):
    """Per object and method: recall_0.10, and in brackets the translation failures
    (translation_failure()) of the object's targets."""
    _, by_method = br.load(folder)
    methods = methods or list(by_method)
    recs = {m: br.frames(by_method.get(m, []), half) for m in methods}
    objs = sorted({r["obj_id"] for v in recs.values() for r in v})
    lines = ["| method | " + " | ".join(f"{o} {OBJECT_NAMES.get(o, '')}" for o in objs) + " |",
             "|" + "---|" * (len(objs) + 1)]
    for m in methods:
        cells = []
        for o in objs:
            t = of_object(recs[m], o)
            cells.append(f"{fmt(sum(br.correct(r, 0.10) for r in t) / len(t))} ({sum(map(translation_failure, t))} of {len(t)})"
                         if t else "-")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def against_other_run(folder, other, other_method, half):
    """Each method of `folder` paired with `other_method` of another run on the same targets
    (matched by scene, image, object and instance; the times are not compared, the runs
    being apart): recall per visibility bin of both, and right / wrong counts."""
    _, mine = br.load(folder)
    _, theirs = br.load(other)
    key = lambda r: (r["scene_id"], r["im_id"], r["obj_id"], r["instance"])  # noqa: E731
    base = {key(r): r for r in br.frames(theirs.get(other_method, []), half)}
    if not base:
        return None
    lines = [f"| method | targets | recall_0.10 | visib <0.5 | 0.5-0.8 | >=0.8 | {other_method} (other run): "
             "recall_0.10 | <0.5 | 0.5-0.8 | >=0.8 | right / wrong against it |", "|" + "---|" * 11]
    for m, v in mine.items():
        recs = [r for r in br.frames(v, half) if key(r) in base]
        if not recs:
            continue
        ref = [base[key(r)] for r in recs]
        cells = [m, str(len(recs))]
        for group in (recs, ref):
            cells.append(fmt(sum(br.correct(r, 0.10) for r in group) / len(group)))
            for b in br.VISIBILITY_BINS:
                g = [r for r in group if br.visibility_bin(r["visib_fract"]) == b]
                cells.append(fmt(sum(br.correct(r, 0.10) for r in g) / len(g)) if g else "-")
        wins = sum(br.correct(a, 0.10) and not br.correct(b, 0.10) for a, b in zip(recs, ref))
        losses = sum(not br.correct(a, 0.10) and br.correct(b, 0.10) for a, b in zip(recs, ref))
        p = br.sign_test(wins, losses)
        cells.append(f"{wins} / {losses} (p {'< 0.001' if p < 0.001 else f'{p:.3f}' if p < 0.01 else f'{p:.2f}'})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def speed_tables(before, after, half):
    """Two runs of the same methods on the same targets, one build before a speed change and
    one after (run one after the other, each on one job): per method, each stage's median
    before and after and the median over the targets of the per-target ratio after / before
    of the total; whether any pose changed (right / wrong counts between the runs and the
    number of identical output poses). Stages are matched by name; a stage that only one
    build reports is listed with '-' on the other side. Then the threads rows of the after
    run: their time over the same method on one thread, target by target, in that run."""
    _, old = br.load(before)
    _, new = br.load(after)
    key = lambda r: (r["scene_id"], r["im_id"], r["obj_id"], r["instance"])  # noqa: E731
    lines = ["| method | stage | ms median before | ms median after |", "|---|---|---|---|"]
    summary = ["| method | targets | ms median before | after | per-target ratio after / before (median) | "
               "identical poses | right / wrong after against before |", "|---|---|---|---|---|---|---|"]
    for m, v in old.items():
        if m not in new:
            continue
        b = {key(r): r for r in br.frames(v, half)}
        a = {key(r): r for r in br.frames(new[m], half) if key(r) in b}
        if not a:
            continue
        ks = sorted(a)
        names = []
        for r in [b[k] for k in ks] + [a[k] for k in ks]:
            names += [st[0] for st in r.get("stages") or [] if st[0] not in names]
        for name in names:
            med = []
            for run in (b, a):
                ms = [1000 * dict((st[0], st[1]) for st in run[k]["stages"]).get(name) for k in ks
                      if name in dict((st[0], st[1]) for st in run[k].get("stages") or [])]
                med.append(fmt(br.percentile(ms, 50), 1) if ms else "-")
            lines.append(f"| {m} | {name} | {med[0]} | {med[1]} |")
        tb = [1000 * b[k]["seconds"] for k in ks]
        ta = [1000 * a[k]["seconds"] for k in ks]
        lines.append(f"| {m} | **total** | {fmt(br.percentile(tb, 50), 1)} | {fmt(br.percentile(ta, 50), 1)} |")
        ratio = br.percentile([y / x for x, y in zip(tb, ta) if x > 0], 50)
        same = sum(a[k]["pose"] == b[k]["pose"] for k in ks)
        wins = sum(br.correct(a[k], 0.10) and not br.correct(b[k], 0.10) for k in ks)
        losses = sum(not br.correct(a[k], 0.10) and br.correct(b[k], 0.10) for k in ks)
        summary.append(f"| {m} | {len(ks)} | {fmt(br.percentile(tb, 50), 1)} | {fmt(br.percentile(ta, 50), 1)} | "
                       f"{fmt(ratio, 2)} | {same} of {len(ks)} | {wins} / {losses} |")
    threads = ["| method | targets | ms median | against | its ms median | per-target ratio (median) | "
               "identical poses |", "|---|---|---|---|---|---|---|"]
    for m, v in new.items():
        if ":threads=" not in m:
            continue
        base_name = re.sub(r":threads=\d+", "", m)
        base = {key(r): r for r in br.frames(new.get(base_name, []), half)}
        recs = [r for r in br.frames(v, half) if key(r) in base]
        if not recs:
            continue
        t1 = [1000 * base[key(r)]["seconds"] for r in recs]
        tn = [1000 * r["seconds"] for r in recs]
        same = sum(r["pose"] == base[key(r)]["pose"] for r in recs)
        threads.append(f"| {m} | {len(recs)} | {fmt(br.percentile(tn, 50), 1)} | {base_name} | "
                       f"{fmt(br.percentile(t1, 50), 1)} | {fmt(br.percentile([y / x for x, y in zip(t1, tn)], 50), 2)} | "
                       f"{same} of {len(recs)} |")
    out = "\n".join(summary) + "\n\n" + "\n".join(lines)
    if len(threads) > 2:
        out += "\n\n" + "\n".join(threads)
    return out


def clutter_tables(folder, half):
    """The clutter-training run (issue 15): every method against ihf and ihf+refine, the
    targets below half visibility, and each object's recall with its translation failures."""
    _, by_method = br.load(folder)
    return (run_line(folder) + "\n\n" + method_table(folder, half, pair_with=("ihf", "ihf+refine")) + "\n\n"
            + low_visibility_table(folder, half, list(by_method)) + "\n\n"
            + "Recall_0.10 per object, and (in brackets) its translation failures: the pose's "
            "translation more than 0.2 diameters from the truth, or no pose.\n\n" + object_table(folder, half))


def preparation_table(folder):
    """Seconds of preparation (PPF model training, forest loading) per method and object."""
    run_info, _ = br.load(folder)
    prep = run_info["prepare_seconds"]
    objs = sorted({int(o) for v in prep.values() for o in v})
    lines = ["| method | " + " | ".join(f"{o} {OBJECT_NAMES.get(o, '')}" for o in objs) + " |",
             "|" + "---|" * (len(objs) + 1)]
    for m, v in prep.items():
        lines.append(f"| {m} | " + " | ".join(fmt(v.get(str(o)), 1) for o in objs) + " |")
    return "\n".join(lines)


def headline(folder):
    """The check-frame tables of one interleaved run with every method: overall, per
    object, the paper's depth protocol on the same records, and the preparation cost."""
    run_info, by_method = br.load(folder)
    recs = {m: br.frames(v, "check") for m, v in by_method.items()}
    tables = {"check_methods": method_table(folder, "check")}
    per_obj = ["| method | " + " | ".join(f"{o} {OBJECT_NAMES[o]}" for o in OBJECT_NAMES) + " |",
               "|" + "---|" * (len(OBJECT_NAMES) + 1)]
    for m, r in recs.items():
        per_obj.append(f"| {m} | " + " | ".join(fmt((lambda s: s and s["r10"])(stats(of_object(r, o))))
                                             for o in OBJECT_NAMES) + " |")
    tables["check_objects"] = "\n".join(per_obj)
    # The paper's protocol: only targets 750 +/- 35 mm from the camera.
    near = {m: br.depth_range(r, 715, 785) for m, r in recs.items()}
    lines = ["| method | targets at 715-785 mm | recall_0.10 | F1_0.08 |", "|---|---|---|---|"]
    for m, r in near.items():
        s = stats(r, run_info["pr_top_k"])
        lines.append(f"| {m} | {len(r)} | {fmt(s and s['r10'])} | {fmt(s and s['f1'])} |")
    tables["check_depth_protocol"] = "\n".join(lines)
    tables["check_preparation"] = preparation_table(folder)
    tables["check_run"] = run_line(folder)
    tables["check_low_visibility"] = low_visibility_table(folder, "check", [m for m in ("ihf", "ihf+refine", "pcl-ppf+icp")
                                                                           if m in recs])

    def figure(path):
        fig, ax = plt.subplots(figsize=(6.5, 4.5))
        for m, r in recs.items():
            s = stats(r)
            if s:
                ax.plot(s["pr"][1], s["pr"][0], label=f"{m} (F1 {s['f1']:.2f})",
                        linestyle="--" if ":" in m else "-")
        ax.set_xlabel("recall (ADD/ADI <= 0.08 diameter)")
        ax.set_ylabel("precision")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
        ax.set_title("LM-O check frames, one interleaved run")
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)

    return tables, figure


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
        user = re.search(r"User time \(seconds\): ([0-9.]+)", log)
        system = re.search(r"System time \(seconds\): ([0-9.]+)", log)
        cpu = float(user.group(1)) + float(system.group(1)) if user and system else None
        sec = None
        if wall:
            sec = 0.0
            for part in wall.group(1).split(":"):
                sec = 60 * sec + float(part)
        cells[o] = (fmt(sec / 60, 1) if sec is not None else "-", fmt(cpu / 60, 1) if cpu is not None else "-",
                    fmt(int(rss.group(1)) / 1e6, 1) if rss else "-", fmt(os.path.getsize(f) / 1e6, 1))
    if not cells:
        return None
    objs = sorted(cells)
    lines = ["| object | " + " | ".join(f"{o} {OBJECT_NAMES[o]}" for o in objs) + " |",
             "|" + "---|" * (len(objs) + 1)]
    for k, name in enumerate(["wall time (min)", "CPU time (min, user + system)", "peak (GB)", "file (MB)"]):
        lines.append(f"| {name} | " + " | ".join(cells[o][k] for o in objs) + " |")
    return "\n".join(lines)


def fill_report(path, blocks):
    """Replaces each <!-- BEGIN generated:NAME --> ... <!-- END generated:NAME --> block of
    the report with the table of that name (blocks without data are left as they are)."""
    if not os.path.isfile(path):
        # (A device or a folder is not a report: the atomic replace below would swap it out.)
        sys.exit(f"make_results.py: the report {path} is not a regular file")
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
