"""report.md of `pipelines/paper.sh`: our Fig. 4, Table I, Fig. 5 and Table II beside the paper's.

It reads what the pipeline left in its output folder (evals/*/summary.json and tables, compare/*,
commands.tsv, logs/*.json) and writes report.md and fig5_mimic_weight.png there; numbers are never
re-typed here: ours come from the evaluations, the paper's from grit_cli.eval.paper.

    python -m grit_cli.eval.paper_report OUT --scale tiny --eval-set heldout --eval-kind heldout
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grit_cli.artifacts import write_text_atomic
from grit_cli.eval import paper
from grit_cli.eval.tables import DASH, Cell, Table, num, paper_pct, pct, text

SCALES = {
    "tiny": "a smoke test on the CPU (2 YCB training objects, 4 grasp types, a few PPO iterations on 16 "
    "worlds, 2 directions x 1 trial): it shows the pipeline runs end to end, its numbers are not "
    "comparable with the paper's",
    "small": "one GPU, minutes per training run (30 YCB objects, all 30 types, 10 trials per direction): "
    "a short-budget reproduction, below the paper's training budget",
    "full": "the paper's budget (30 YCB objects, all 30 types, 1,500 PPO iterations, 8 x 30 trials)",
}
EVAL_KINDS = {
    "robocasa": "RoboCasa's Objaverse objects (the paper's novel-object set), downloaded from the registry",
    "heldout": "the builtin procedural set, held out from training (RoboCasa was not downloaded: no "
    "--robocasa-registry, or it could not be built), so it is not the paper's 373 RoboCasa objects",
}


def _load(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def _eval(out: Path, run: str, eval_set: str, mode: str) -> dict[str, Any] | None:
    return _load(out / "evals" / run / f"{eval_set}_{mode}" / "summary.json")


def _rel(out: Path, p: Path) -> str:
    return str(p.relative_to(out))


def _section_file(out: Path, path: Path, heading_level: int = 3) -> list[str]:
    """A Markdown file of an evaluation, its headings pushed one level down, or a note it is missing."""
    if not path.exists():
        return [f"_{_rel(out, path)} is missing: its step did not finish._", ""]
    lines = []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            line = "#" * (heading_level - 3) + line
        lines.append(line)
    return lines + [""]


def fig4_table(out: Path, eval_set: str, fixed: str) -> Table:
    """Fig. 4: overall and per-category success of each policy beside the paper's overall figure."""
    g = _eval(out, "grit", eval_set, "all")
    rows_src = [
        ("RDG", _eval(out, "rdg", eval_set, fixed), "success"),
        ("GraspXL", _eval(out, "graspxl", eval_set, fixed), "success"),
        ("Ours", _eval(out, "grit", eval_set, "plan"), "success"),
        ("Ours (Oracle)", g, "oracle"),
    ]
    cats = list(paper.CATEGORY_TITLES)
    header = ["Policy", "evaluated with", "Paper SR [%]", "Our SR [%]", "95 % CI"]
    header += [paper.CATEGORY_TITLES[c] for c in cats] + ["Trials"]
    rows = []
    for name, s, key in rows_src:
        how = {"success": f"fixed type {fixed}", "oracle": "all types, best 3 per category"}[key]
        if name == "Ours":
            how = "the planner's type per object"
        cells = [text(name), text(how), paper_pct(paper.FIG4_OVERALL[name])]
        if s is None:
            rows.append(cells + [Cell(None, DASH)] * (2 + len(cats) + 1))
            continue
        if key == "oracle":
            o = s.get("oracle") or {}
            cells += [pct(o.get("overall")), Cell(None, DASH)]
            cells += [pct((o.get("per_category") or {}).get(c)) for c in cats]
        else:
            lo, hi = s.get("success_ci95") or (None, None)
            ci = DASH if lo is None else f"{100 * lo:.1f}–{100 * hi:.1f}"
            cells += [pct(s.get("success")), text(ci)]
            cells += [pct((s.get("by_category") or {}).get(c, {}).get("success")) for c in cats]
        rows.append(cells + [Cell(s.get("trials"), f"{s.get('trials', 0):,}")])
    notes = [
        "Paper: Fig. 4's overall success rates as quoted in its text (373 RoboCasa objects x 240 trials); "
        "the paper gives the per-category bars only as a figure. RDG and GraspXL are not taxonomy-"
        "conditioned: the type they are evaluated with only sets the wrist approach."
    ]
    return Table("Fig. 4: generalization to novel objects", header, rows, notes)


def _groups(s: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    return (s or {}).get("finger_groups") or {}


def table_ii(out: Path, eval_set: str) -> Table:
    """Table II: SR, Prec. and MJE per finger group for W.o BPS, Naive sum (w_mimic = 1) and Ours."""
    runs = {"W.o BPS": "no-bps", "Naive sum": "naive-sum-w1.0", "Ours": "grit"}
    header = ["Finger usage", "Method", "SR [%] paper", "SR [%] ours", "Prec. paper", "Prec. ours"]
    header += ["MJE paper", "MJE ours", "Trials"]
    rows = []
    for g in ("2-3", "4-5"):
        for method, run in runs.items():
            sr, prec, mje = paper.TABLE_II[(g, method)]
            r = _groups(_eval(out, run, eval_set, "all")).get(g) or {}
            rows.append(
                [text(f"{g.replace('-', '–')} fingers"), text(method)]
                + [paper_pct(sr), pct(r.get("success"), 1)]
                + [Cell(prec, f"{prec:.2f}"), num(r.get("precision"), 2)]
                + [Cell(mje, f"{mje:.3g}"), num(r.get("mje"), 3), Cell(r.get("n"), f"{r.get('n', 0):,}")]
            )
    notes = ["Ours: every type the policy learned, grouped by the digits it uses (the paper's grouping)."]
    return Table("Table II: visual features and reward formulation", header, rows, notes)


# Fig. 5's swept formulations: (label, run-name prefix); run <prefix>-w<w> for each weight w
FIG5_SERIES = (("naive sum", "naive-sum"), ("RDG*", "rdg-mimic"), ("GraspXL*", "graspxl-mimic"))
Fig5Row = tuple[str, str | None, dict[str, Any] | None]  # (series, w_mimic or None for GRIT, summary)


def fig5_rows(out: Path, eval_set: str, weights: Sequence[str]) -> list[Fig5Row]:
    """Each additive formulation at each w_mimic of the sweep (the baselines retrained with the
    taxonomy's observation and mimic term: the paper's asterisk), then GRIT's."""
    rows: list[Fig5Row] = [
        (series, w, _eval(out, f"{prefix}-w{w}", eval_set, "all"))
        for series, prefix in FIG5_SERIES
        for w in weights
    ]
    return rows + [("GRIT (multiplicative, no weight)", None, _eval(out, "grit", eval_set, "all"))]


def fig5_table(rows: Sequence[Fig5Row]) -> Table:
    """Fig. 5 as a table: MJE, contact precision and success for each formulation and w_mimic, and GRIT."""
    body = []
    for series, w, s in rows:
        s = s or {}
        name = series if w is None else f"{series}, w_mimic = {w}"
        body.append([text(name), num(s.get("mje"), 3), num(s.get("precision"), 3), pct(s.get("success"))])
        body[-1].append(Cell(s.get("trials"), f"{s.get('trials', 0):,}" if s else DASH))
    notes = [
        "The paper shows Fig. 5 only as bars (no numbers in its text): its claim is that the additive "
        "formulations (RDG* and GraspXL*: retrained with the taxonomy's observation and + w_mimic * "
        "alpha_mimic) trade MJE, precision and success against each other as w_mimic changes while GRIT "
        "stays strong on all three without a weight to tune."
    ]
    header = ["Policy", "MJE [rad] ↓", "Prec. ↑", "SR [%] ↑", "Trials"]
    return Table("Fig. 5: sensitivity to the mimic weight", header, body, notes)


def fig5_plot(rows: Sequence[Fig5Row], path: Path) -> bool:
    """Fig. 5's three panels (MJE, precision, success vs w_mimic per formulation, GRIT as a line);
    False without data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweep = [r for r in rows if r[1] is not None]
    grit = next((s for _, w, s in rows if w is None), None)
    if grit is None and not any(s for _, _, s in sweep):
        return False
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    colors = dict(zip([name for name, _ in FIG5_SERIES], ("tab:orange", "tab:green", "tab:red"), strict=True))
    for ax, (key, title, scale) in zip(
        axes, (("mje", "Joint error [rad] ↓", 1), ("precision", "Contact precision ↑", 1),
               ("success", "Success rate [%] ↑", 100)), strict=True,
    ):  # fmt: skip
        for series, color in colors.items():
            pts = [
                (float(w), scale * s[key])
                for n, w, s in sweep
                if n == series and s and s.get(key) is not None
            ]
            if pts:
                ax.plot(*zip(*pts, strict=True), "o-", color=color, label=series)
        if grit and grit.get(key) is not None:
            ax.axhline(scale * grit[key], color="tab:blue", label="GRIT")
        ax.set_xscale("log")
        ax.set_xlabel("w_mimic")
        ax.set_title(title)
    axes[-1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def training_table(out: Path) -> Table:
    """Each teacher and the student as trained: budget, throughput and last success rate."""
    header = ["Run", "Iterations", "Env steps", "Worlds", "Device", "Train time [s]", "Success (train)"]
    rows = []
    logs = out / "logs"
    for path in sorted(logs.glob("*_teacher-*.json")) + sorted(logs.glob("*_distill.json")):
        s = _load(path) or {}
        rows.append(
            [text(Path(str(s.get("run", path.stem))).name), text(str(s.get("iterations")))]
            + [Cell(s.get("env_steps"), f"{s.get('env_steps') or 0:,}"), text(str(s.get("num_envs")))]
            + [text(f"{s.get('device')} ({s.get('backend')})"), num(s.get("seconds"), 0)]
            + [pct(s.get("success_rate"), 1)]
        )
    notes = ["Success (train): the last iteration's success rate in training, on the training objects."]
    return Table("Training runs", header, rows, notes)


def _setup(out: Path, eval_set: str) -> list[str]:
    """What differs from the paper's setup, read from the artifacts themselves."""
    lines = []
    g = _eval(out, "grit", eval_set, "all")
    if g:
        p = g.get("protocol") or {}
        lo, hi = g.get("success_ci95") or (0.0, 0.0)
        lines.append(
            f"- Protocol: {g.get('objects')} objects x {p.get('directions')} directions x "
            f"{p.get('trials')} trials per type ({g.get('trials', 0):,} trials for GRIT's "
            f"{len(g.get('taxonomies', []))} types; "
            f"the paper: {paper.PROTOCOL['objects']} x 8 x 30). GRIT's overall 95 % interval is "
            f"{100 * lo:.1f}–{100 * hi:.1f} %: differences smaller than that are noise."
        )
    plans = _load(out / "plans" / eval_set / "plans.json") or {}
    used = sorted({(v.get("backend"), v.get("model")) for v in (plans.get("plans") or {}).values()}, key=str)
    if used:
        lines.append(
            "- Planner: "
            + ", ".join(f"{b} ({m})" for b, m in used)
            + " (the paper: Gemini 3 on camera images; the offline planner uses the geometry and Table I)."
        )
    return lines + [""]


def _commands(out: Path) -> list[str]:
    path = out / "commands.tsv"
    if not path.exists():
        return ["_commands.tsv is missing._", ""]
    with path.open() as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    lines = ["| step | seconds | result | command |", "|:---|---:|:---|:---|"]
    for r in rows:
        res = _load(out / "logs" / f"{r['step']}.json") or {}
        state = "failed" if r["status"] != "0" else ("skipped" if res.get("skipped") else "ran")
        cmd = r["command"].replace("|", "\\|")
        lines.append(f"| {r['step']} | {r['seconds']} | {state} | `{cmd}` |")
    total = sum(int(r["seconds"]) for r in rows)
    lines += ["", f"{len(rows)} steps, {total} s in this invocation (skipped steps were done before)."]
    return lines + [""]


def _versions(out: Path) -> list[str]:
    info = _load(out / "logs" / "info.json")
    if info is None:
        return ["_logs/info.json is missing._", ""]
    return ["```json", json.dumps(info, indent=1, sort_keys=True), "```", ""]


def write_paper_report(
    out: Path, scale: str, eval_set: str, eval_kind: str, fixed: str = "large_diameter",
    weights: Sequence[str] = (),
) -> Path:  # fmt: skip
    """Assemble report.md in the pipeline's output folder `out`; returns its path."""
    out = Path(out)
    weights = list(weights) or sorted(
        (p.name.removeprefix("naive-sum-w") for p in (out / "runs").glob("naive-sum-w*")), key=float
    )
    md = [f"# GRIT paper experiments, scale `{scale}`", ""]
    md += [f"- Scale: {SCALES.get(scale, scale)}."]
    md += [f"- Evaluation set `{eval_set}`: {EVAL_KINDS[eval_kind]}."]
    info = _load(out / "logs" / "info.json") or {}
    if info:
        md.append(
            f"- grit {info.get('grit')} on {info.get('platform')}; torch devices "
            f"{', '.join(info.get('torch_devices') or [])}, "
            f"warp devices {', '.join(info.get('warp_devices') or [])}."
        )
    md.append(
        f"- The paper's protocol: {paper.PROTOCOL['objects']} objects x {paper.PROTOCOL['directions']} "
        f"directions x {paper.PROTOCOL['trials']} trials ({paper.TRIALS_PER_TYPE:,} trials per type)."
    )
    md += _setup(out, eval_set)
    md += ["## Training", "", training_table(out).markdown()]
    md += ["## Fig. 4: success on novel objects", "", fig4_table(out, eval_set, fixed).markdown()]
    md += ["All policies side by side (`grit eval --compare`):", ""]
    md += _section_file(out, out / "compare" / "fig4" / "compare.md", 4)
    md += ["![Fig. 4](compare/fig4/compare.png)", ""]

    md += ["## Table I: success by taxonomy and category", ""]
    gall = out / "evals" / "grit" / f"{eval_set}_all"
    for name in ("taxonomy_vs_paper", "taxonomy_category"):
        md += _section_file(out, gall / "tables" / f"{name}.md", 4)
    md += [f"![Table I]({_rel(out, gall / 'plots' / 'taxonomy_category.png')})", ""]

    rows = fig5_rows(out, eval_set, weights)
    md += ["## Fig. 5: the mimic weight w_mimic", "", fig5_table(rows).markdown()]
    if fig5_plot(rows, out / "fig5_mimic_weight.png"):
        md += ["![Fig. 5](fig5_mimic_weight.png)", ""]

    md += ["## Table II: ablations", "", table_ii(out, eval_set).markdown()]
    md += _section_file(out, out / "compare" / "table2" / "compare.md", 4)
    md += ["![Table II](compare/table2/compare_finger_groups.png)", ""]

    md += ["## Every evaluation", ""]
    for p in sorted((out / "evals").glob("*/*/report.md")):
        s = _load(p.parent / "summary.json") or {}
        sr = "–" if s.get("success") is None else f"{100 * s['success']:.2f} %"
        md.append(f"- [{_rel(out, p.parent)}]({_rel(out, p)}): {s.get('trials', 0):,} trials, SR {sr}")
    md += ["", "## Commands", "", "Run in this folder with `GRIT_HOME` set to it:", ""]
    md += _commands(out)
    md += ["## Versions (`grit info --json`)", ""] + _versions(out)
    path = out / "report.md"
    write_text_atomic(path, "\n".join(md))
    return path


def main(argv: Sequence[str] | None = None) -> None:
    """Command line of the pipeline's report step."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="the pipeline's output folder")
    ap.add_argument("--scale", default="tiny", choices=sorted(SCALES))
    ap.add_argument("--eval-set", default="heldout")
    ap.add_argument("--eval-kind", default="heldout", choices=sorted(EVAL_KINDS))
    ap.add_argument("--fixed", default="large_diameter", help="the fixed type the baselines ran with")
    a = ap.parse_args(argv)
    print(write_paper_report(a.out, a.scale, a.eval_set, a.eval_kind, a.fixed))


if __name__ == "__main__":
    main()
