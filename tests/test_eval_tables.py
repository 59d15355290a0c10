"""grit eval tables, plots, success table and shard merging from a small per-trial file (no physics)."""

from __future__ import annotations

import csv
import io
import json
import math

import h5py
import numpy as np
import pytest
from PIL import Image

from grit_cli.errors import GritError
from grit_cli.eval import report
from grit_cli.eval import tables as T
from grit_cli.eval.trials import Trials, empty_columns, merge, read_trials, write_trials
from grit_cli.plan.success_table import load_success_table

NAMES = {
    "objects": ["013_apple", "030_fork", "077_rubiks_cube"],
    "categories": ["fruit_vegetable", "household_utensil_tool", "other"],
    "taxonomies": ["large_diameter", "tripod", "tip_pinch", "power_sphere"],
    "taxonomy_names": ["Large Diameter", "Tripod", "Tip Pinch", "Power Sphere"],
    "feix_ids": [1, 14, 24, 11],
    "finger_groups": ["4-5", "2-3", "2-3", "4-5"],
}
# successes out of 8 trials (2 directions x 4) per taxonomy (rows) and object (columns)
SUCCESS = np.array([[8, 2, 6], [6, 4, 4], [1, 7, 2], [7, 5, 0]])


def small_run(mode: str = "all", seed: int = 0) -> Trials:
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(4):
        for o in range(3):
            for d in range(2):
                for i in range(4):
                    rows.append((o, k, d, i, int(d * 4 + i < SUCCESS[k, o])))
    a = np.array(rows)
    n = len(a)
    cols = empty_columns(n)
    cols.update(
        object=a[:, 0],
        category=a[:, 0],
        taxonomy=a[:, 1],
        direction=a[:, 2],
        trial=a[:, 3],
        success=a[:, 4].astype(bool),
        index=np.arange(n),
        length=np.full(n, 130),
        azimuth=a[:, 2] * np.pi,
        elevation=np.full(n, np.radians(30)),
    )
    held = a[:, 4] == 1
    cols["precision"] = np.where(held, rng.uniform(0.2, 1.0, n), np.nan).astype(np.float32)
    cols["mje"] = np.where(held, rng.uniform(0.0, 0.3, n), np.nan).astype(np.float32)
    attrs = {
        "mode": mode,
        "object_set": "mini",
        "run": "runs/x",
        "protocol": {"directions": 2, "trials": 4},
        "policy": {"name": "x", "formulation": "grit", "bps": True, "checkpoint": "c"},
        "shard": "",
    }
    return Trials(cols, dict(NAMES), attrs)


@pytest.fixture()
def trials_file(tmp_path):
    path = tmp_path / "trials.h5"
    write_trials(path, small_run())
    return path


def test_trials_file_round_trips(trials_file):
    t, ref = read_trials(trials_file), small_run()
    assert len(t) == 96 and t.names == ref.names and t.attrs["protocol"] == {"directions": 2, "trials": 4}
    for k, v in ref.columns.items():
        np.testing.assert_array_equal(t[k], v)  # NaN compare equal here
    assert t["precision"].dtype == np.float32 and t["success"].dtype == np.bool_


def test_taxonomy_matrix_marks_best_and_worst_and_spread(trials_file):
    t = read_trials(trials_file)
    table = T.taxonomy_matrix(t)
    md = table.markdown()
    assert "**100.00**" in md  # large diameter on the apple: 8/8, best of its column
    assert "<u>12.50</u>" in md  # tip pinch on the apple: 1/8, worst
    assert "<u>0.00</u>" in md  # power sphere on the cube (category other)
    rows = list(csv.reader(io.StringIO(table.csv())))
    assert rows[0][:4] == ["Grasp taxonomy (Feix id)", "Fruit & Vegetable", "Household", "other".capitalize()]
    tip = next(r for r in rows if r[0] == "Tip Pinch (24)")
    assert [float(x) for x in tip[1:4]] == pytest.approx([12.5, 87.5, 25.0])
    assert float(tip[4]) == pytest.approx(100 * 10 / 24) and tip[5] == "24"
    spread = rows[-1]
    assert spread[0].startswith("Performance spread")
    assert [float(x) for x in spread[1:4]] == pytest.approx([87.5, 62.5, 75.0])


def test_category_and_finger_tables_and_oracle(trials_file):
    t = read_trials(trials_file)
    md = T.category_table(t, "x (grit)").markdown()
    overall = SUCCESS.sum() / 96
    assert f"| x (grit) | {100 * SUCCESS[:, 0].sum() / 32:.2f} | {100 * SUCCESS[:, 1].sum() / 32:.2f} |" in md
    assert f"{100 * overall:.2f}" in md
    # oracle: best 3 per category: apple 8,7,6 -> 87.5; fork 7,5,4 -> 66.67; cube 6,4,2 -> 50
    assert "oracle (best 3 types per category) | 87.50 | 66.67 | 50.00 | 68.06 |" in md
    assert "paper, Fig. 4: Ours | – | – | – | 87.9 |" in md
    fg = list(csv.reader(io.StringIO(T.finger_table(t, "x").csv())))
    ours = {r[0]: r for r in fg if r[1] == "x"}
    small = t.select(np.isin(t["taxonomy"], [1, 2]))
    assert float(ours["2-3 fingers"][2]) == pytest.approx(100 * small["success"].mean())
    assert float(ours["2-3 fingers"][3]) == pytest.approx(np.nanmean(small["precision"]), rel=1e-5)
    assert float(ours["2-3 fingers"][4]) == pytest.approx(np.nanmean(small["mje"]), rel=1e-5)
    assert int(ours["2-3 fingers"][6]) == int(small["success"].sum())  # precision defined when held
    paper_rows = [r for r in fg if r[1].startswith("paper:")]
    assert (
        len(paper_rows) == 6 and ["2-3 fingers", "paper: Ours", "79.5", "0.63", "0.097"] == paper_rows[2][:5]
    )


def test_report_writes_tables_plots_and_a_success_table_grit_plan_reads(trials_file, tmp_path):
    t = read_trials(trials_file)
    summary = report.summarize(
        t, {"protocol": t.attrs["protocol"], "run": "runs/x", "policy": t.attrs["policy"]}
    )
    files = report.write_report(tmp_path / "out", t, summary, "x (grit)")
    for f in (
        "report.md",
        "summary.json",
        "success_table.json",
        "tables/taxonomy_category.csv",
        "tables/taxonomy_vs_paper.md",
        "tables/finger_groups.md",
        "plots/taxonomy_category.png",
        "plots/success_by_category.png",
        "plots/finger_groups.png",
    ):
        assert f in files
    for p in (tmp_path / "out" / "plots").glob("*.png"):
        with Image.open(p) as im:
            assert im.size[0] > 300 and im.size[1] > 200
    st = load_success_table(tmp_path / "out" / "success_table.json")
    assert st.rate("tripod", "household_utensil_tool") == pytest.approx(4 / 8)
    assert st.rate("tip_pinch", "fruit_vegetable") == pytest.approx(1 / 8)
    assert "other" not in st.success["tripod"]  # grit plan knows the paper's three categories only
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["success"] == pytest.approx(SUCCESS.sum() / 96) and s["oracle"]["top"] == 3
    assert s["best_worst"]["fruit_vegetable"] == {
        "best": "large_diameter",
        "worst": "tip_pinch",
        "spread": 0.875,
    }
    md = (tmp_path / "out" / "report.md").read_text()
    assert (
        "![taxonomy_category](plots/taxonomy_category.png)" in md and "88.78" in md
    )  # paper's Table I beside


def test_compare_table_puts_runs_beside_the_paper(tmp_path):
    a, b = small_run(), small_run("fixed").select(small_run()["taxonomy"] == 1)
    table = T.compare_table([("grit", a), ("naive", b)])
    rows = {r[0]: r for r in csv.reader(io.StringIO(table.csv()))}
    assert float(rows["grit"][1]) == pytest.approx(100 * SUCCESS.sum() / 96)
    assert float(rows["naive"][1]) == pytest.approx(100 * SUCCESS[1].sum() / 24)
    assert rows["naive"][8] == ""  # no 4-5 finger trials in that run
    assert rows["paper: RDG"][1] == "81.9" and rows["paper: Ours (Oracle)"][1] == "92.3"
    assert rows["paper: Naive sum"][5:8] == ["80.6", "0.49", "0.23"]
    assert "grit: oracle" in rows
    text = report.write_compare(tmp_path / "cmp", [("grit", a), ("naive", b)])
    assert "paper: GraspXL" in text and (tmp_path / "cmp" / "compare.png").exists()


def test_shards_merge_back_and_bad_merges_are_one_sentence():
    full = small_run()
    parts = [full.select((full["index"] * 3) // 96 == i) for i in range(3)]
    for i, p in enumerate(parts):
        p.attrs["shard"] = f"{i}/3"
    merged = merge(parts[::-1], ["c", "b", "a"])
    for k, v in full.columns.items():
        np.testing.assert_array_equal(merged[k], v)
    with pytest.raises(GritError, match="more than one shard"):
        merge([parts[0], parts[0]], ["a", "a"])
    other = small_run()
    other.attrs["protocol"] = {"directions": 8, "trials": 30}
    with pytest.raises(GritError, match="differ in 'protocol'"):
        merge([parts[0], other.select(other["index"] >= 32)], ["a", "b"])


def test_a_foreign_or_missing_trials_file_is_one_sentence(tmp_path):
    with pytest.raises(GritError, match="does not exist"):
        read_trials(tmp_path / "nowhere.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(GritError, match="carries no grit contract") as e:
        read_trials(tmp_path / "other.h5")
    assert "\n" not in e.value.message and not math.isnan(len(e.value.message))
