"""The GRIT paper's evaluation figures, for the report and `grit eval --compare` to show beside ours.

Source: /work/shared/paper/grit-paper.tex, Sec. "Experiments". Table I comes from
grit_cli.plan.success_table (the one place it is typed in); Fig. 4's overall success rates are the
numbers quoted in the text of Sec. "Evaluating Generalization to Novel Objects"; Table II is
`tab:ablation_study`. The paper's protocol: 373 RoboCasa objects (135 / 82 / 156 per category),
240 trials per object (8 approach directions 45 degrees apart x 30 randomized initial wrist positions).
"""

from __future__ import annotations

from grit_cli.plan.success_table import paper_table
from grit_cli.taxonomy.feix import CATEGORIES, PAPER_NAMES, PAPER_TABLE_I, lookup

PROTOCOL = {
    "objects": 373,
    "per_category": dict(zip(CATEGORIES, (135, 82, 156), strict=True)),
    "directions": 8,
    "trials": 30,
    "trials_per_object": 240,
}
TRIALS_PER_TYPE = PROTOCOL["objects"] * PROTOCOL["trials_per_object"]  # 89,520

# The paper's column titles for our category keys.
CATEGORY_TITLES = {
    "fruit_vegetable": "Fruit & Vegetable",
    "household_utensil_tool": "Household",
    "packed_goods_drink_bread": "Packed Goods",
}

# Fig. 4 (overall success rate over all trials, %), as quoted in the text.
FIG4_OVERALL = {"RDG": 81.9, "GraspXL": 86.0, "Ours": 87.9, "Ours (Oracle)": 92.3}
# Which `reward.formulation` of our environment reproduces each of Fig. 4's policies.
FIG4_FORMULATION = {"RDG": "rdg", "GraspXL": "graspxl", "Ours": "grit"}

# Table II: (finger group, method) -> (SR %, contact precision, MJE rad).
TABLE_II = {
    ("2-3", "W.o BPS"): (76.2, 0.55, 0.12),
    ("2-3", "Naive sum"): (80.6, 0.49, 0.23),
    ("2-3", "Ours"): (79.5, 0.63, 0.097),
    ("4-5", "W.o BPS"): (83.3, 0.91, 0.15),
    ("4-5", "Naive sum"): (81.1, 0.90, 0.39),
    ("4-5", "Ours"): (85.7, 0.93, 0.19),
}
# Which policy settings reproduce each of Table II's methods.
TABLE_II_SETTINGS = {"W.o BPS": "obs.bps=false", "Naive sum": "reward.formulation=naive-sum", "Ours": "grit"}


def table_i() -> dict[str, dict[str, float]]:
    """Table I as percentages: {taxonomy slug: {category: success %}} for the paper's 16 types."""
    t = paper_table()
    return {slug: {c: round(100 * r, 2) for c, r in row.items()} for slug, row in t.success.items()}


def table_i_order() -> list[str]:
    """The slugs of Table I's rows, in the paper's order."""
    return [lookup(n).slug for n in PAPER_TABLE_I]


def paper_name(slug: str) -> str:
    """The name the paper's tables use for a taxonomy (Feix 'Medium Wrap' is its 'Medium Diameter')."""
    name = lookup(slug).name
    return PAPER_NAMES.get(name, name)


def table_i_spread() -> dict[str, float]:
    """Table I's 'Performance Spread (Best-Worst)' row, per category (%)."""
    t = table_i()
    return {c: round(max(r[c] for r in t.values()) - min(r[c] for r in t.values()), 2) for c in CATEGORIES}
