"""The paper's tables from per-trial results, as Markdown and CSV.

- success by category and overall (Fig. 4's quantities), with the oracle for `all` runs;
- the taxonomy x category success matrix with best (bold), worst (underlined) and the spread
  (Table I), and the same matrix beside the paper's values;
- the 2-3 vs 4-5 finger ablation with SR, Prec. and MJE (Table II);
- the comparison of several evaluations (GRIT against baselines and ablations) with the paper's figures.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Sequence

from grit_cli.eval import metrics as M
from grit_cli.eval import paper
from grit_cli.eval.trials import Trials
from grit_cli.taxonomy.feix import CATEGORIES

DASH = "–"


def metric_note(t: Trials) -> str:
    """How SR, Prec. and MJE were measured and averaged, with this run's success rule."""
    r = t.attrs.get("success_rule") or {}
    h, hold, tau = r.get("height", 0.05), r.get("hold", 3.0), r.get("tau_eval", 0.3)
    return (
        f"SR: successful trials / all trials (object lifted >= {100 * h:g} cm above rest and held "
        f"{hold:g} s; a trial whose physics diverged counts as a failure). Prec. (intended / all object "
        f"contacts while holding) and MJE (mean squared joint error beyond tau_eval = {tau:g} rad while "
        "holding) are averaged over the trials where they are defined: Prec. over trials with object "
        "contact while holding, MJE over trials that held the object."
    )


@dataclasses.dataclass
class Cell:
    value: float | int | str | None  # what CSV gets
    text: str  # what Markdown shows
    mark: str = ""  # "bold" | "underline"


@dataclasses.dataclass
class Table:
    title: str
    header: list[str]
    rows: list[list[Cell]]
    notes: list[str] = dataclasses.field(default_factory=list)

    def markdown(self) -> str:
        def show(c: Cell) -> str:
            return {"bold": f"**{c.text}**", "underline": f"<u>{c.text}</u>"}.get(c.mark, c.text)

        lines = [f"### {self.title}", "", "| " + " | ".join(self.header) + " |"]
        lines.append("|" + "|".join([":---"] + ["---:"] * (len(self.header) - 1)) + "|")
        lines += ["| " + " | ".join(show(c) for c in r) + " |" for r in self.rows]
        if self.notes:
            for n in self.notes:
                lines += ["", f"_{n}_"]
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.header)
        for r in self.rows:
            w.writerow(["" if c.value is None else c.value for c in r])
        return buf.getvalue()


def text(s: str) -> Cell:
    return Cell(s, s)


def pct(rate: float | None, digits: int = 2) -> Cell:
    """A rate in 0..1 shown as a percentage."""
    if rate is None or (isinstance(rate, float) and math.isnan(rate)):
        return Cell(None, DASH)
    return Cell(round(100 * rate, 4), f"{100 * rate:.{digits}f}")


def num(x: float | None, digits: int = 3) -> Cell:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return Cell(None, DASH)
    return Cell(round(float(x), 6), f"{x:.{digits}f}")


def count(n: int) -> Cell:
    return Cell(int(n), f"{int(n):,}")


def paper_pct(p: float | None) -> Cell:
    """A percentage quoted from the paper."""
    return Cell(None, DASH) if p is None else Cell(p, f"{p:.1f}")


def category_title(c: str) -> str:
    return paper.CATEGORY_TITLES.get(c, c.replace("_", " ").capitalize())


def taxonomy_title(t: Trials, slug: str) -> str:
    i = t.names["taxonomies"].index(slug)
    fid = t.names["feix_ids"][i]
    return f"{t.names['taxonomy_names'][i]} ({fid})" if fid is not None else t.names["taxonomy_names"][i]


# ----------------------------------------------------------------------------- one evaluation


def category_table(t: Trials, label: str) -> Table:
    """Success rate by object category and overall; `all` runs add the mean over types and the oracle."""
    cats = M.category_order(t)
    header = ["Policy"] + [category_title(c) for c in cats] + ["Overall", "Trials"]
    bycat = M.by(t, "category", cats)
    rows = [[text(label)] + [pct(bycat[c].success) for c in cats] + [pct(M.rates(t).success), count(len(t))]]
    notes = [
        metric_note(t),
        "Overall: all trials pooled (the paper's 'mean success rate across all trials').",
    ]
    ntax = len(M.taxonomy_order(t))
    if t.attrs.get("mode") == "all":
        o = M.oracle(t)
        if o is not None:
            rows.append(
                [text(f"{label}: oracle (best {o.top} types per category)")]
                + [pct(o.per_category[c]) for c in cats]
                + [pct(o.overall), count(len(t))]
            )
            notes.append(
                f"Oracle: per category, the mean success of its best {o.top} of the {ntax} taxonomies "
                "(the paper's upper bound); overall weighs the categories by their trials. "
                "The row above it pools all taxonomies."
            )
    for k, v in paper.FIG4_OVERALL.items():
        rows.append(
            [text(f"paper, Fig. 4: {k}")] + [Cell(None, DASH)] * len(cats) + [paper_pct(v), Cell(None, DASH)]
        )
    notes.append(
        "Paper rows: overall success on its 373 RoboCasa objects, as quoted in its text (per-category "
        "values are only in its figure); ours are on the object set named in the title."
    )
    return Table(f"Success rate (%) by object category: {t.attrs.get('object_set', '')}", header, rows, notes)


def taxonomy_matrix(t: Trials) -> Table:
    """Table I: success (%) per taxonomy (rows) and category (columns); best bold, worst underlined."""
    mx = M.matrix(t)
    cats = M.category_order(t)
    bw = M.best_worst(mx)
    header = ["Grasp taxonomy (Feix id)"] + [category_title(c) for c in cats] + ["All", "Trials"]
    by_tax = M.by(t, "taxonomy")
    rows = []
    for s, row in mx.items():
        cells = [text(taxonomy_title(t, s))]
        for c in cats:
            cell = pct(row[c].success) if c in row else Cell(None, DASH)
            if c in row and len(mx) > 1 and bw[c][2] > 0:
                cell.mark = "bold" if s == bw[c][0] else "underline" if s == bw[c][1] else ""
            cells.append(cell)
        rows.append(cells + [pct(by_tax[s].success), count(by_tax[s].n)])
    spread = [pct(bw[c][2]) if c in bw else Cell(None, DASH) for c in cats]
    rows.append([text("Performance spread (best–worst)"), *spread, Cell(None, DASH), Cell(None, DASH)])
    notes = ["**Bold**: best taxonomy of the category; <u>underlined</u>: worst.", metric_note(t)]
    return Table(
        f"Success rate (%) per grasp taxonomy and object category: {t.attrs.get('object_set', '')}",
        header,
        rows,
        notes,
    )


def taxonomy_vs_paper(t: Trials) -> Table | None:
    """Our matrix beside the paper's Table I for the 16 types it reports (None if none of them ran)."""
    mx = M.matrix(t)
    ref = paper.table_i()
    slugs = [s for s in paper.table_i_order() if s in mx]
    if not slugs:
        return None
    header = ["Grasp taxonomy (paper's name)"]
    for c in CATEGORIES:
        header += [f"{category_title(c)} (ours)", f"{category_title(c)} (paper)"]
    rows = []
    for s in slugs:
        cells = [text(paper.paper_name(s))]
        for c in CATEGORIES:
            cells += [
                pct(mx[s][c].success) if c in mx[s] else Cell(None, DASH),
                Cell(ref[s][c], f"{ref[s][c]:.2f}"),
            ]
        rows.append(cells)
    spread, bw = paper.table_i_spread(), M.best_worst({s: mx[s] for s in slugs})
    cells = [text("Performance spread (best–worst)")]
    for c in CATEGORIES:
        cells += [pct(bw[c][2]) if c in bw else Cell(None, DASH), Cell(spread[c], f"{spread[c]:.2f}")]
    rows.append(cells)
    notes = [
        "Paper: Table I, its policy on 373 RoboCasa objects; ours: the object set of this evaluation. "
        "Spreads here are over the types listed."
    ]
    return Table("Success rate (%) per taxonomy: ours beside the paper's Table I", header, rows, notes)


def finger_table(t: Trials, label: str) -> Table:
    """Table II's layout: the 2-3 and 4-5 finger groups with SR, Prec. and MJE, beside the paper's rows."""
    groups = M.by(t, "finger_group", ["2-3", "4-5"])
    header = [
        "Finger usage",
        "Method",
        "SR [%] ↑",
        "Prec. ↑",
        "MJE ↓",
        "Trials",
        "Trials with Prec.",
        "Trials with MJE",
    ]
    rows = []
    for g in ("2-3", "4-5"):
        if g in groups:
            r = groups[g]
            rows.append(
                [
                    text(f"{g} fingers"),
                    text(label),
                    pct(r.success, 1),
                    num(r.precision, 3),
                    num(r.mje, 3),
                    count(r.n),
                    count(r.n_precision),
                    count(r.n_mje),
                ]
            )
        for (pg, method), (sr, prec, mje) in paper.TABLE_II.items():
            if pg == g:
                rows.append(
                    [
                        text(f"{g} fingers"),
                        text(f"paper: {method}"),
                        paper_pct(sr),
                        Cell(prec, f"{prec:.2f}"),
                        Cell(mje, f"{mje:.3g}"),
                        Cell(None, DASH),
                        Cell(None, DASH),
                        Cell(None, DASH),
                    ]
                )
    notes = [
        metric_note(t),
        "Finger groups by the digits each template engages (thumb included): 2–3 or 4–5.",
    ]
    return Table("Finger-group ablation (Table II layout)", header, rows, notes)


# ----------------------------------------------------------------------------- several evaluations


def compare_table(runs: Sequence[tuple[str, Trials]]) -> Table:
    """Several evaluations side by side (overall, categories, finger groups), then the paper's figures."""
    cats = []
    for _, t in runs:
        cats += [c for c in M.category_order(t) if c not in cats]
    cats = [c for c in CATEGORIES if c in cats] + sorted(set(cats) - set(CATEGORIES))
    header = (
        ["Policy", "Overall SR [%]"]
        + [f"{category_title(c)} SR" for c in cats]
        + [f"{g} {m}" for g in ("2–3", "4–5") for m in ("SR", "Prec.", "MJE")]
        + ["Trials"]
    )
    rows = []
    for label, t in runs:
        bycat = M.by(t, "category", cats)
        groups = M.by(t, "finger_group", ["2-3", "4-5"])
        cells = [text(label), pct(M.rates(t).success)]
        cells += [pct(bycat[c].success) if c in bycat else Cell(None, DASH) for c in cats]
        for g in ("2-3", "4-5"):
            r = groups.get(g)
            cells += [pct(r.success, 1), num(r.precision), num(r.mje)] if r else [Cell(None, DASH)] * 3
        rows.append(cells + [count(len(t))])
        o = M.oracle(t) if t.attrs.get("mode") == "all" else None
        if o is not None:
            rows.append(
                [text(f"{label}: oracle")]
                + [pct(o.overall)]
                + [pct(o.per_category.get(c)) for c in cats]
                + [Cell(None, DASH)] * 6
                + [count(len(t))]
            )
    blank = [Cell(None, DASH)] * len(cats)
    for k, v in paper.FIG4_OVERALL.items():
        grp = []
        for g in ("2-3", "4-5"):
            ref = paper.TABLE_II.get((g, k))
            grp += (
                [paper_pct(ref[0]), Cell(ref[1], f"{ref[1]:.2f}"), Cell(ref[2], f"{ref[2]:.3g}")]
                if ref
                else [Cell(None, DASH)] * 3
            )
        rows.append([text(f"paper: {k}"), paper_pct(v)] + blank + grp + [Cell(None, DASH)])
    for k in ("W.o BPS", "Naive sum"):
        grp = []
        for g in ("2-3", "4-5"):
            sr, prec, mje = paper.TABLE_II[(g, k)]
            grp += [paper_pct(sr), Cell(prec, f"{prec:.2f}"), Cell(mje, f"{mje:.3g}")]
        rows.append([text(f"paper: {k}"), Cell(None, DASH)] + blank + grp + [Cell(None, DASH)])
    notes = [
        metric_note(runs[0][1]),
        "Paper rows: overall SR from Fig. 4 (RDG, GraspXL, Ours with the planner's taxonomy, Oracle); finger "
        "groups from Table II (W.o BPS, Naive sum, Ours). Reward settings that reproduce them: "
        + ", ".join(f"{k} = {v}" for k, v in {**paper.FIG4_FORMULATION, **paper.TABLE_II_SETTINGS}.items())
        + ".",
    ]
    return Table("Policies compared", header, rows, notes)
