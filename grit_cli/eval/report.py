"""An evaluation folder's derived outputs: summary.json, tables (Markdown, CSV), plots, the
success table `grit plan --success-table` reads, and report.md that puts them together."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from grit_cli.artifacts import write_json_atomic, write_text_atomic
from grit_cli.eval import metrics as M
from grit_cli.eval import paper, plots
from grit_cli.eval import tables as T
from grit_cli.eval.trials import Trials
from grit_cli.plan.success_table import SCHEMA as SUCCESS_TABLE_SCHEMA
from grit_cli.taxonomy.feix import CATEGORIES

SUMMARY_SCHEMA = 1
SUCCESS_TABLE = "success_table.json"


def _clean(x: Any) -> Any:
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    return x


def summarize(t: Trials, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers of an evaluation: overall, by category, taxonomy, finger group, matrix, oracle."""
    overall = M.rates(t)
    o = M.oracle(t) if t.attrs.get("mode") == "all" else None
    mx = M.matrix(t)
    s: dict[str, Any] = {"schema": SUMMARY_SCHEMA, **extra}
    s.update(
        trials=len(t),
        objects=len(set(t["object"].tolist())),
        success=overall.success,
        success_ci95=list(overall.ci95),
        precision=overall.precision,
        mje=overall.mje,
        failed=overall.failed,
        by_category={k: r.to_json() for k, r in M.by(t, "category").items()},
        by_taxonomy={k: r.to_json() for k, r in M.by(t, "taxonomy").items()},
        finger_groups={k: r.to_json() for k, r in M.by(t, "finger_group", ["2-3", "4-5"]).items()},
        matrix={s_: {c: r.success for c, r in row.items()} for s_, row in mx.items()},
        best_worst={c: {"best": b, "worst": w, "spread": sp} for c, (b, w, sp) in M.best_worst(mx).items()},
        oracle=None
        if o is None
        else {
            "per_category": o.per_category,
            "chosen": o.chosen,
            "overall": o.overall,
            "top": o.top,
        },
    )
    s["headline"] = (
        {"label": "oracle", "success": o.overall}
        if o is not None and t.attrs.get("headline") == "oracle"
        else {"label": "overall", "success": overall.success}
    )
    return _clean(s)


def success_table(t: Trials) -> dict[str, Any]:
    """{"schema": 1, "success": {slug: {category: rate}}} over the paper's categories (for grit plan)."""
    mx = M.matrix(t)
    rows = {s: {c: round(r.success, 6) for c, r in row.items() if c in CATEGORIES} for s, row in mx.items()}
    return {"schema": SUCCESS_TABLE_SCHEMA, "success": {s: r for s, r in rows.items() if r}}


def _write_table(folder: Path, name: str, table: T.Table) -> str:
    write_text_atomic(folder / f"{name}.md", table.markdown())
    write_text_atomic(folder / f"{name}.csv", table.csv())
    return table.markdown()


def write_report(folder: Path, t: Trials, summary: dict[str, Any], label: str) -> list[str]:
    """Tables, plots, the success table and report.md into `folder`; returns the files written."""
    folder = Path(folder)
    tdir, pdir = folder / "tables", folder / "plots"
    tdir.mkdir(parents=True, exist_ok=True)
    pdir.mkdir(parents=True, exist_ok=True)
    md = [f"# Evaluation: {label} on {t.attrs.get('object_set', '')} ({t.attrs.get('mode', '')})", ""]
    md += _header_lines(summary) + [""]
    md.append(_write_table(tdir, "success_by_category", T.category_table(t, label)))
    if len(M.taxonomy_order(t)) > 1 or t.attrs.get("mode") != "plan":
        md.append(_write_table(tdir, "taxonomy_category", T.taxonomy_matrix(t)))
    vs = T.taxonomy_vs_paper(t) if t.attrs.get("mode") != "plan" else None
    if vs is not None:
        md.append(_write_table(tdir, "taxonomy_vs_paper", vs))
    md.append(_write_table(tdir, "finger_groups", T.finger_table(t, label)))
    figs = [
        plots.category_bars(t, pdir / "success_by_category.png", label),
        plots.finger_panels([(label, t)], pdir / "finger_groups.png"),
    ]
    if t.attrs.get("mode") != "plan":
        figs.append(plots.heatmap(t, pdir / "taxonomy_category.png"))
        write_json_atomic(folder / SUCCESS_TABLE, success_table(t))
    md += ["### Plots", ""] + [f"![{p.stem}](plots/{p.name})" for p in figs] + [""]
    videos = summary.get("videos") or []
    if videos:
        md += ["### Videos", ""] + [
            f"- [{Path(v['file']).name}]({v['file']}): {v['caption']}" for v in videos
        ]
    write_text_atomic(folder / "report.md", "\n".join(md) + "\n")
    write_json_atomic(folder / "summary.json", summary)
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def _header_lines(s: Mapping[str, Any]) -> list[str]:
    p = s.get("protocol", {})
    tm = s.get("timing", {})
    lines = [
        f"- Policy: `{s.get('run')}` ({s.get('policy', {}).get('kind')}, reward "
        f"{s.get('policy', {}).get('formulation')}, BPS {s.get('policy', {}).get('bps')})",
        f"- Protocol: {s.get('objects')} objects x {p.get('directions')} directions x "
        f"{p.get('trials')} trials per taxonomy, elevation {p.get('elevation_deg')} deg, "
        f"object yaw {p.get('object_yaw_deg')} deg, "
        f"seed {p.get('seed')}; {s.get('trials'):,} trials ({s.get('failed')} diverged)",
        f"- Overall success {100 * s['success']:.2f} % (95 % CI {100 * s['success_ci95'][0]:.2f}–"
        f"{100 * s['success_ci95'][1]:.2f})"
        if s.get("success") is not None
        else "- Overall success: –",
    ]
    if s.get("oracle"):
        lines.append(
            f"- Oracle (best {s['oracle']['top']} types per category): {100 * s['oracle']['overall']:.2f} %"
        )
    if tm:
        lines.append(
            f"- Timing: {tm.get('protocol_s', 0):.1f} s for the protocol "
            f"({tm.get('trials_per_s', 0):,.1f} trials/s, {tm.get('num_envs')} worlds, "
            f"{tm.get('backend')} on {tm.get('device_name') or tm.get('device')}); "
            f"the paper's {paper.TRIALS_PER_TYPE:,} trials per taxonomy at this rate: "
            f"{tm.get('paper_protocol_s_per_type', float('nan')):.0f} s"
        )
    return lines


def write_compare(folder: Path, runs: Sequence[tuple[str, Trials]]) -> str:
    """compare.md / compare.csv and the side-by-side plots for several evaluations."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    table = T.compare_table(runs)
    text = _write_table(folder, "compare", table)
    plots.compare_bars(runs, folder / "compare.png")
    plots.finger_panels(runs, folder / "compare_finger_groups.png")
    write_text_atomic(
        folder / "report.md",
        "# Policies compared\n\n"
        + text
        + "\n![compare](compare.png)\n\n![finger groups](compare_finger_groups.png)\n",
    )
    return text
