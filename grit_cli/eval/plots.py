"""Figures of an evaluation (matplotlib, Agg): taxonomy x category heatmap, per-category bars,
the finger-group metrics (Table II / Fig. 5 quantities) and several runs side by side."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from grit_cli.eval import metrics as M
from grit_cli.eval import paper
from grit_cli.eval.tables import category_title, taxonomy_title
from grit_cli.eval.trials import Trials


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    _plt().close(fig)
    return path


def heatmap(t: Trials, path: Path) -> Path:
    """Success (%) per taxonomy (rows) and category (columns), annotated."""
    plt = _plt()
    mx = M.matrix(t)
    cats = M.category_order(t)
    data = np.array([[100 * mx[s][c].success if c in mx[s] else np.nan for c in cats] for s in mx])
    fig, ax = plt.subplots(figsize=(2.0 + 1.6 * len(cats), 1.2 + 0.32 * len(mx)))
    im = ax.imshow(data, cmap="viridis", vmin=0, vmax=100, aspect="auto")
    ax.set_xticks(range(len(cats)), [category_title(c) for c in cats], rotation=20, ha="right")
    ax.set_yticks(range(len(mx)), [taxonomy_title(t, s) for s in mx], fontsize=8)
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            if np.isfinite(data[i, j]):
                ax.text(
                    j,
                    i,
                    f"{data[i, j]:.0f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if data[i, j] < 60 else "black",
                )
    fig.colorbar(im, ax=ax, label="success rate (%)")
    ax.set_title(f"Success per taxonomy and category ({t.attrs.get('object_set', '')})", fontsize=10)
    return _save(fig, path)


def category_bars(t: Trials, path: Path, label: str) -> Path:
    """Success by category and overall with 95 % intervals; the oracle beside for `all` runs."""
    plt = _plt()
    cats = M.category_order(t)
    groups = [*cats, "overall"]
    rs = {**M.by(t, "category", cats), "overall": M.rates(t)}
    o = M.oracle(t) if t.attrs.get("mode") == "all" else None
    series = [(label, [rs[g].success for g in groups], [rs[g].ci95 for g in groups])]
    if o is not None:
        series.append((f"oracle (best {o.top})", [*[o.per_category[c] for c in cats], o.overall], None))
    fig, ax = plt.subplots(figsize=(2.0 + 1.5 * len(groups), 3.6))
    width = 0.8 / len(series)
    x = np.arange(len(groups))
    for k, (name, vals, ci) in enumerate(series):
        v = 100 * np.array(vals)
        err = None
        if ci is not None:
            lo, hi = np.array([c[0] for c in ci]) * 100, np.array([c[1] for c in ci]) * 100
            err = np.clip(np.stack([v - lo, hi - v]), 0.0, None)
        ax.bar(x + (k - (len(series) - 1) / 2) * width, v, width, yerr=err, capsize=3, label=name)
    for k, (name, v) in enumerate(paper.FIG4_OVERALL.items()):
        ax.plot(
            [len(groups) - 1.4, len(groups) - 0.6],
            [v, v],
            lw=1,
            ls="--",
            color=f"C{k + 2}",
            label=f"paper {name}: {v}",
        )
    ax.set_xticks(x, [category_title(g) if g != "overall" else "Overall" for g in groups], rotation=15)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(f"Success by category ({t.attrs.get('object_set', '')})", fontsize=10)
    return _save(fig, path)


def finger_panels(runs: Sequence[tuple[str, Trials]], path: Path) -> Path:
    """SR, Prec. and MJE per finger group for each run, beside the paper's Table II."""
    plt = _plt()
    groups = ("2-3", "4-5")
    series = []
    for label, t in runs:
        by = M.by(t, "finger_group", list(groups))
        none = M.Rates.empty()
        series.append((label, [by.get(g, none) for g in groups], None))
    for method in ("W.o BPS", "Naive sum", "Ours"):
        series.append((f"paper: {method}", [paper.TABLE_II[(g, method)] for g in groups], "paper"))
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    x = np.arange(len(groups))
    width = 0.8 / len(series)
    for j, (title, arrow) in enumerate((("SR [%]", "↑"), ("Prec.", "↑"), ("MJE", "↓"))):
        ax = axes[j]
        for k, (name, vals, kind) in enumerate(series):
            if kind == "paper":
                v = [r[j] for r in vals]
            else:
                v = [(100 * r.success, r.precision, r.mje)[j] for r in vals]
            ax.bar(
                x + (k - (len(series) - 1) / 2) * width,
                v,
                width,
                label=name,
                hatch="//" if kind == "paper" else None,
                alpha=0.6 if kind == "paper" else 1.0,
            )
        ax.set_xticks(x, [f"{g} fingers" for g in groups])
        ax.set_title(f"{title} {arrow}", fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=min(len(series), 4))
    fig.tight_layout(rect=(0, 0.06 + 0.04 * ((len(series) - 1) // 4), 1, 1))
    fig.savefig(path, dpi=130)
    _plt().close(fig)
    return path


def compare_bars(runs: Sequence[tuple[str, Trials]], path: Path) -> Path:
    """Runs side by side: success per category and overall, with the paper's Fig. 4 overall values."""
    plt = _plt()
    cats: list[str] = []
    for _, t in runs:
        cats += [c for c in M.category_order(t) if c not in cats]
    groups = [*cats, "overall"]
    fig, ax = plt.subplots(figsize=(2.5 + 1.8 * len(groups), 3.8))
    n = len(runs) + 1
    width = 0.8 / n
    x = np.arange(len(groups))
    for k, (label, t) in enumerate(runs):
        by = M.by(t, "category", cats)
        v = [100 * by[c].success if c in by else np.nan for c in cats] + [100 * M.rates(t).success]
        ax.bar(x + (k - (n - 1) / 2) * width, v, width, label=label)
    px = x[-1] + (n - 1 - (n - 1) / 2) * width
    for k, (name, v) in enumerate(paper.FIG4_OVERALL.items()):
        ax.bar(px + (k - 1.5) * width / 4, v, width / 4, color="0.6", hatch="//", edgecolor="0.3")
        ax.text(px + (k - 1.5) * width / 4, v + 1, name, rotation=90, ha="center", va="bottom", fontsize=6)
    ax.set_xticks(
        x,
        [category_title(g) if g != "overall" else "Overall (hatched: paper Fig. 4)" for g in groups],
        rotation=15,
    )
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 110)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title("Policies compared", fontsize=10)
    return _save(fig, path)
