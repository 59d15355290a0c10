"""grit eval metrics on hand-computed trials, and the paper's numbers as transcribed (no physics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grit_cli.eval import metrics as M
from grit_cli.eval import paper
from grit_cli.eval.trials import Trials, empty_columns

NAN = math.nan
CATS = ["fruit_vegetable", "household_utensil_tool", "other"]
TAX = ["large_diameter", "tripod", "tip_pinch", "power_sphere"]


def trials(rows, mode="all") -> Trials:
    """rows: (object, category, taxonomy, success, precision, mje, failed)."""
    cols = empty_columns(len(rows))
    for j, key in enumerate(("object", "category", "taxonomy", "success", "precision", "mje", "failed")):
        cols[key] = np.array([r[j] for r in rows])
    cols["index"] = np.arange(len(rows))
    names = {
        "objects": ["apple", "spatula", "cube"],
        "categories": CATS,
        "taxonomies": TAX,
        "taxonomy_names": ["Large Diameter", "Tripod", "Tip Pinch", "Power Sphere"],
        "feix_ids": [1, 14, 24, 11],
        "finger_groups": ["4-5", "2-3", "2-3", "4-5"],
    }
    return Trials(cols, names, {"mode": mode, "object_set": "test"})


def test_success_precision_mje_average_as_the_paper_defines():
    t = trials(
        [
            (0, 0, 0, 1, 1.0, 0.02, 0),
            (0, 0, 0, 1, 0.5, 0.04, 0),
            (0, 0, 0, 0, NAN, 0.06, 0),  # held, no contact while holding: no precision
            (0, 0, 0, 0, NAN, NAN, 0),  # never held
            (0, 0, 0, 0, NAN, NAN, 1),  # diverged: a failure
        ]
    )
    r = M.rates(t)
    assert r.n == 5 and r.success == pytest.approx(2 / 5)
    assert r.precision == pytest.approx(0.75) and r.n_precision == 2
    assert r.mje == pytest.approx(0.04) and r.n_mje == 3
    assert r.failed == 1
    # Wilson 95 % interval of 2 / 5, by hand: (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)
    z, n, p = 1.96, 5, 0.4
    mid, half = (
        (p + z * z / (2 * n)) / (1 + z * z / n),
        z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n),
    )
    assert r.ci95 == pytest.approx((mid - half, mid + half))
    assert r.to_json()["precision"] == 0.75 and M.rates(t.select(t["failed"])).to_json()["precision"] is None


def test_matrix_best_worst_spread_and_oracle():
    # per (taxonomy, category) success counts out of 4 trials each; object 0 fruit, 1 household, 2 other
    table = {  # tax: (fruit, household, other)
        0: (4, 1, 2),
        1: (3, 2, 2),
        2: (0, 4, 1),
        3: (2, 3, 0),
    }
    rows = []
    for k, succ in table.items():
        for o, s in enumerate(succ):
            rows += [(o, o, k, int(i < s), NAN, NAN, 0) for i in range(4)]
    t = trials(rows)
    mx = M.matrix(t)
    assert mx["large_diameter"]["fruit_vegetable"].success == 1.0
    assert mx["tip_pinch"]["fruit_vegetable"].success == 0.0
    bw = M.best_worst(mx)
    assert bw["fruit_vegetable"] == ("large_diameter", "tip_pinch", 1.0)
    assert bw["household_utensil_tool"] == ("tip_pinch", "large_diameter", 0.75)
    assert M.category_order(t) == CATS  # the paper's categories first, then YCB's "other"
    o = M.oracle(t)
    # best 3 per category: fruit 4,3,2 -> 0.75; household 4,3,2 -> 0.75; other 2,2,1 -> 5/12
    assert o.per_category == pytest.approx(
        {"fruit_vegetable": 0.75, "household_utensil_tool": 0.75, "other": 5 / 12}
    )
    assert o.chosen["fruit_vegetable"] == ["large_diameter", "tripod", "power_sphere"]
    assert o.overall == pytest.approx((0.75 + 0.75 + 5 / 12) / 3)  # equal trials per category
    assert M.oracle(t.select(t["taxonomy"] < 2)) is None  # fewer than 3 types: no oracle
    g = M.by(t, "finger_group")
    assert g["2-3"].success == pytest.approx((3 + 2 + 2 + 0 + 4 + 1) / 24)
    assert g["4-5"].success == pytest.approx((4 + 1 + 2 + 2 + 3 + 0) / 24)


def test_oracle_weighs_categories_by_their_trials():
    # fruit: 2 objects (8 trials per type), household: 1 object (4 trials per type)
    rows = []
    for k, (fv, hh) in enumerate(((8, 0), (4, 4), (0, 2))):
        for i in range(8):
            rows.append((i % 2, 0, k, int(i < fv), NAN, NAN, 0))
        for i in range(4):
            rows.append((2, 1, k, int(i < hh), NAN, NAN, 0))
    o = M.oracle(trials(rows))
    assert o.per_category["fruit_vegetable"] == pytest.approx(0.5)
    assert o.per_category["household_utensil_tool"] == pytest.approx(0.5)
    assert o.overall == pytest.approx((0.5 * 8 + 0.5 * 4) / 12)


def test_paper_numbers_as_transcribed():
    assert paper.TRIALS_PER_TYPE == 89_520
    assert sum(paper.PROTOCOL["per_category"].values()) == paper.PROTOCOL["objects"]
    # Table I's own spread row, recomputed from its cells
    assert paper.table_i_spread() == {
        "fruit_vegetable": 25.07,
        "household_utensil_tool": 12.12,
        "packed_goods_drink_bread": 14.85,
    }
    t1 = paper.table_i()
    assert (
        t1["power_sphere"]["fruit_vegetable"] == 88.78
        and t1["medium_wrap"]["packed_goods_drink_bread"] == 94.31
    )
    assert paper.paper_name("medium_wrap") == "Medium Diameter"
    # the text's claims about Table II: +28.57 % precision and -57.83 % MJE for 2-3 fingers vs naive sum
    ours, naive = paper.TABLE_II[("2-3", "Ours")], paper.TABLE_II[("2-3", "Naive sum")]
    assert ours[1] / naive[1] - 1 == pytest.approx(0.2857, abs=1e-4)
    assert 1 - ours[2] / naive[2] == pytest.approx(0.5783, abs=1e-4)
    assert paper.FIG4_OVERALL["Ours"] - paper.FIG4_OVERALL["RDG"] == pytest.approx(6.0)


@pytest.mark.parametrize("n", [1, 6, 11, 21, 22, 30, 240])
def test_wilson_interval_contains_the_rate_exactly_at_the_edges(n):
    # 0 of n once gave a lower bound a rounding error above 0, and the success plot's error bar
    # (rate - lower) came out negative, which matplotlib refuses: grit eval crashed on a policy
    # that never lifts
    assert M.wilson(0, n)[0] == 0.0
    assert M.wilson(n, n)[1] == 1.0
    for k in range(0, n + 1, max(1, n // 5)):
        lo, hi = M.wilson(k, n)
        assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_success_plot_of_a_policy_that_never_succeeds(tmp_path):
    from grit_cli.eval import plots

    # 44 trials per category, a count whose 0-of-n bound used to round above 0
    t = trials([(o, o, k, 0, NAN, NAN, 1) for o in range(3) for k in range(4) for _ in range(11)])
    assert plots.category_bars(t, tmp_path / "bars.png", "none").stat().st_size > 0
