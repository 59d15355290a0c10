"""grit plan offline: geometry from meshes and depth, category and taxonomy choice, the success
table, and the command line (object sets, images with depth, bad input)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_DATA, missing, run_grit
from PIL import Image

from grit_cli.errors import GritError
from grit_cli.plan import PlanOptions, load_plans, run_plan
from grit_cli.plan.backends.offline import OfflineBackend, infer_category
from grit_cli.plan.candidates import sample_candidates
from grit_cli.plan.geometry import from_mesh
from grit_cli.plan.success_table import load_success_table, paper_table
from grit_cli.taxonomy.feix import BY_ID, CATEGORIES, GRIT_TYPES, lookup

PAPER = SHARED_DATA.parent / "paper" / "grit-paper.tex"


@pytest.fixture(scope="module")
def ycb(ycb_dir) -> dict:
    """name -> (manifest entry, geometry) for the 30 YCB objects."""
    m = json.loads((ycb_dir / "manifest.json").read_text())
    return {o["name"]: (o, from_mesh(ycb_dir / o["file"])) for o in m["objects"]}


@pytest.fixture
def no_keys(monkeypatch, tmp_path):
    for k in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY"):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("GRIT_KEYS", str(tmp_path / "none"))


def _choose(g, task="pick up the object", category=None, table=None):
    cat = category or infer_category(g)[0]
    return OfflineBackend(table or paper_table()).choose(
        task, GRIT_TYPES, sample_candidates(g.center), g, cat
    )


def test_mesh_features_measure_known_shapes(ycb):
    _, ball = ycb["tennis_ball"]
    np.testing.assert_allclose(ball.extents, [0.067] * 3, atol=0.003)
    assert 0.8 < ball.roundness < 1.3 and ball.planarity < 0.3 and 0.45 < ball.fill < 0.6  # sphere: pi/6
    _, box = ycb["cracker_box"]
    np.testing.assert_allclose(box.extents, [0.2133, 0.1638, 0.0717], atol=0.005)
    assert box.planarity > 0.7 and box.fill > 0.85 and box.roundness < 0.6
    assert box.height == pytest.approx(0.2133, abs=0.005) and box.wrap_width == pytest.approx(
        0.0717, abs=0.005
    )
    _, can = ycb["tomato_soup_can"]
    assert 0.7 < can.fill < 0.85  # cylinder: pi/4
    _, spoon = ycb["spoon"]
    assert spoon.closing_width < 0.025 and spoon.elongation > 4
    _, mug = ycb["mug"]
    assert mug.concavity > 0.03 > ycb["apple"][1].concavity


def test_category_from_geometry_on_ycb(ycb):
    # The rules were set looking at these objects: this guards them, it does not measure generalization.
    labelled = [(o["category"], infer_category(g)[0]) for o, g in ycb.values() if o["category"] in CATEGORIES]
    correct = sum(a == b for a, b in labelled)
    assert len(labelled) == 25 and correct >= 23, labelled


def test_choices_follow_the_geometry(ycb):
    apple = _choose(ycb["apple"][1])
    assert apple.taxonomy.name == "Power Sphere"
    can = _choose(ycb["tomato_soup_can"][1]).taxonomy
    assert can.opposition == "palm" and can.id in (1, 2, 3)  # a diameter wrap
    spoon = _choose(ycb["spoon"][1]).taxonomy  # thin and flat: wraps fail on it (the paper's knife)
    assert spoon.opposition != "palm" and spoon.grasp_class == "precision"
    dice = _choose(ycb["dice"][1]).taxonomy
    assert dice.grasp_class == "precision" and set(dice.vf2) <= {2, 3}
    can_plan = _choose(ycb["tomato_soup_can"][1])
    cand = sample_candidates(ycb["tomato_soup_can"][1].center)[can_plan.candidate]
    assert cand.elevation_deg < 90  # a tall object is wrapped from the side, not from the top
    flat = _choose(ycb["gelatin_box"][1])
    assert sample_candidates(ycb["gelatin_box"][1].center)[flat.candidate].elevation_deg == 90


def test_task_text_switches_between_power_and_precision(ycb):
    sponge = ycb["foam_brick"][1]  # the paper's sponge example, on the closest YCB object
    squeeze = _choose(sponge, "pick up the sponge to squeeze it")
    gentle = _choose(sponge, "pick up the sponge gently, without squeezing it")
    assert squeeze.taxonomy.grasp_class == "power" and gentle.taxonomy.grasp_class == "precision"
    assert "squeeze" in squeeze.rationale
    named = _choose(sponge, "hold it with a lateral tripod grasp")
    assert named.taxonomy.name == "Lateral Tripod"


def test_measured_success_table_drives_the_choice(ycb, tmp_path):
    apple = ycb["apple"][1]
    table = {"schema": 1, "success": {t.slug: {c: 0.5 for c in CATEGORIES} for t in GRIT_TYPES}}
    table["success"]["tripod"]["fruit_vegetable"] = 0.99
    p = tmp_path / "success.json"
    p.write_text(json.dumps(table))
    assert _choose(apple, table=load_success_table(p)).taxonomy.name == "Tripod"
    # Without it, the paper's prior: Power Sphere. The same table as CSV in percent reads the same.
    csv = tmp_path / "success.csv"
    rows = ["taxonomy,category,success"] + [
        f"{t.id},{c},{99 if (t.slug, c) == ('tripod', 'fruit_vegetable') else 50}"
        for t in GRIT_TYPES
        for c in CATEGORIES
    ]
    csv.write_text("\n".join(rows) + "\n")
    assert load_success_table(csv).success == load_table_json(p)
    for bad, msg in [
        ("taxonomy,category,success\ntripod,fruit,0.5\n", "unknown object category"),
        ("taxonomy,category,success\ntripod,fruit_vegetable,high\n", "not a number"),
        ("taxonomy,category,success\ntripod,fruit_vegetable,150\n", "outside 0..1"),
        ("taxonomy,category,success\nno_such_grasp,fruit_vegetable,0.5\n", "unknown grasp type"),
        ("taxonomy,cat\n", "columns"),
    ]:
        csv.write_text(bad)
        with pytest.raises(GritError, match=msg):
            load_success_table(csv)


def load_table_json(p: Path) -> dict:
    return load_success_table(p).success


def test_builtin_prior_is_the_papers_table_i():
    t = paper_table()
    assert len(t.success) == 16 and all(set(r) == set(CATEGORIES) for r in t.success.values())
    assert t.success["medium_wrap"]["packed_goods_drink_bread"] == pytest.approx(0.9431)
    if not PAPER.exists():
        missing(f"paper source not found at {PAPER}")
    tex = PAPER.read_text()
    rows = re.findall(
        r"^([A-Z][A-Za-z0-9 ]+?)\s*&\s*([\d.{}\\a-z]+)\s*&\s*([\d.{}\\a-z]+)\s*&\s*([\d.{}\\a-z]+)", tex, re.M
    )
    found = 0
    for name, *cells in rows:
        name = {"Medium Diameter": "Medium Wrap"}.get(name.strip(), name.strip())
        try:
            slug = lookup(name).slug
        except GritError:
            continue
        values = [float(re.sub(r"[^\d.]", "", c)) / 100 for c in cells]
        assert [t.success[slug][c] for c in CATEGORIES] == pytest.approx(values), name
        found += 1
    assert found == 16


def test_taxonomy_set_restricts_the_choice(ycb, no_keys, tmp_path, ycb_dir):
    opts = PlanOptions(
        mesh=ycb_dir / "013_apple.obj", taxonomy_set=("tripod", "24", "Palmar Pinch"), out=tmp_path / "o"
    )
    plan = load_plans(run_plan(opts).out)["013_apple"]
    assert plan["taxonomy"]["id"] in (14, 24, 9) and plan["allowed_taxonomies"] == [14, 24, 9]
    with pytest.raises(GritError, match="not one of GRIT's 30"):
        run_plan(
            PlanOptions(mesh=ycb_dir / "013_apple.obj", taxonomy_set=("writing tripod",), out=tmp_path / "p")
        )


# ----------------------------------------------------------------------------- images with depth


def _render_scene(ycb_dir: Path, mesh_file: str, tmp_path: Path, pos=(0.03, -0.02)) -> dict:
    """RGB and depth of a YCB object on a table, rendered by MuJoCo, with the camera's parameters
    (the scene of grit bench plan-depth)."""
    from grit_cli.bench.plan_depth import render_on_table

    try:
        return render_on_table(ycb_dir / mesh_file, tmp_path, pos)
    except Exception as e:
        if "gl" in str(e).lower() or "render" in e.__class__.__name__.lower():
            pytest.skip(f"MuJoCo offscreen rendering unavailable ({e.__class__.__name__})")
        raise


def test_depth_image_gives_the_objects_size_and_position(ycb_dir, ycb, tmp_path, no_keys):
    s = _render_scene(ycb_dir, "005_tomato_soup_can.obj", tmp_path)
    res = run_plan(PlanOptions(images=(s["image"],), task="pick up the can", out=tmp_path / "out"))
    plan = load_plans(res.out)["scene"]  # depth and camera found beside the image
    assert plan["frame"] == "world" and plan["object"]["source"] == "depth" and plan["object"]["partial"]
    can = ycb["tomato_soup_can"][1]
    assert plan["object"]["height_m"] == pytest.approx(can.height, abs=0.01)
    assert plan["object"]["wrap_width_m"] == pytest.approx(can.wrap_width, abs=0.015)
    true_xy = np.array(s["pos"]) + can.center[:2]
    np.testing.assert_allclose(plan["object_position"][:2], true_xy, atol=0.02)
    assert plan["object_position"][2] == pytest.approx(can.height / 2, abs=0.01)
    assert BY_ID[plan["taxonomy"]["id"]].opposition == "palm"
    ann = np.asarray(Image.open(res.out / "scene.annotated.png"))
    for color in ((255, 0, 0), (0, 255, 0), (0, 0, 255)):
        assert np.all(ann == color, axis=-1).sum() > 50

    # Without extrinsics the table plane defines the world; a 16-bit millimetre PNG reads the same.
    mm = tmp_path / "mm"
    mm.mkdir()
    img = mm / "can.png"
    Image.open(s["image"]).save(img)
    Image.fromarray(np.round(s["depth"] * 1000).astype(np.uint16)).save(mm / "can.depth.png")
    intr = s["intrinsics"]
    opts = PlanOptions(
        images=(img,), intrinsics=(intr["fx"], intr["fy"], intr["cx"], intr["cy"]), out=mm / "out"
    )
    table_plan = load_plans(run_plan(opts).out)["can"]
    assert table_plan["frame"] == "table"
    assert table_plan["object"]["height_m"] == pytest.approx(can.height, abs=0.01)
    assert table_plan["object_position"][2] == pytest.approx(can.height / 2, abs=0.01)


def test_rgb_only_uses_the_default_camera(tmp_path, no_keys):
    img = tmp_path / "photo.jpg"
    Image.new("RGB", (400, 300), (120, 110, 100)).save(img)
    res = run_plan(PlanOptions(images=(img,), task="pick up the mug", out=tmp_path / "o"))
    plan = load_plans(res.out)["photo"]
    assert plan["frame"] == "default" and "default" in plan["camera"]["source"]
    assert plan["object"] is None and plan["category"] is None and plan["object_position"] == [0, 0, 0]
    assert not np.array_equal(
        np.asarray(Image.open(res.out / "photo.annotated.png")), np.asarray(Image.open(img))
    )
    # Several images in one command: one plans.json, one annotated image each.
    other = tmp_path / "shelf.png"
    Image.new("RGB", (320, 240), (40, 60, 80)).save(other)
    many = run_plan(PlanOptions(images=(img, other), task="pick up the mug gently", out=tmp_path / "m"))
    assert set(load_plans(many.out / "plans.json")) == {"photo", "shelf"}
    assert (many.out / "shelf.annotated.png").exists() and not (many.out / "plan.json").exists()


# ----------------------------------------------------------------------------- the command line


def test_cli_plans_a_whole_object_set(ycb_dir, tmp_path):
    env = {
        "GEMINI_API_KEY": "",
        "GOOGLE_API_KEY": "",
        "OPENAI_API_KEY": "",
        "GRIT_KEYS": str(tmp_path / "none"),
    }
    out = tmp_path / "ycb_plans"
    r = run_grit("plan", "--mesh-dir", str(ycb_dir), "--out", str(out), "--json", cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    plans = load_plans(out / "plans.json")
    assert len(plans) == 30 and set(plans) == set(summary["plans"]) and "013_apple" in plans
    assert {p["backend"] for p in plans.values()} == {"offline"}
    sources = [p["category_source"] for p in plans.values()]
    assert sources.count("manifest") == 25 and sources.count("geometry") == 5  # "other" is inferred
    again = run_grit("plan", "--mesh-dir", str(ycb_dir), "--out", str(out), "--json", cwd=tmp_path, env=env)
    assert again.returncode == 0 and json.loads(again.stdout)["skipped"] is True
    assert "up to date" in again.stderr


def test_object_set_surface_points(tmp_path, ycb, no_keys, monkeypatch):
    import h5py

    from grit_cli.artifacts import ASSETS, h5_stamp
    from grit_cli.plan.geometry import load_mesh_points

    set_dir = tmp_path / "objects" / "mini"
    set_dir.mkdir(parents=True)
    with h5py.File(set_dir / "objects.h5", "w") as f:
        h5_stamp(f, ASSETS)
        for name in ("apple", "spoon"):
            g = f.create_group(f"objects/{name}")
            g["surface/points"] = load_mesh_points(SHARED_DATA / "ycb" / ycb[name][0]["file"])
            g.attrs["category"] = ycb[name][0]["category"]
    monkeypatch.setenv("GRIT_HOME", str(tmp_path))
    plans = load_plans(run_plan(PlanOptions(objects="mini", out=tmp_path / "p")).out)
    assert set(plans) == {"apple", "spoon"} and plans["apple"]["taxonomy"]["name"] == "Power Sphere"
    assert plans["spoon"]["category_source"] == "object set"


@pytest.mark.parametrize(
    "args, message",
    [
        ([], "nothing to plan for"),
        (["--image", "missing.png"], "does not exist"),
        (["--image", "x.png", "--mesh-dir", "."], "not several"),
        (["--image", "x.png", "--intrinsics", "500,500"], "takes 4"),
        (["--image", "x.png", "--category", "fruit"], "unknown category"),
        (["--image", "x.png", "--backend", "claude"], "unknown backend"),
        (["--image", "x.png", "--success-table", "none.json"], "does not exist"),
        (["--image", "x.png", "--out", "busy"], "not a grit plan folder"),
        (["--image", "x.png", "--set", "atempts=2"], "did you mean 'attempts'"),
    ],
)
def test_cli_bad_input_is_one_sentence_and_exit_2(args, message, tmp_path):
    Image.new("RGB", (64, 48)).save(tmp_path / "x.png")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("keep me")
    r = run_grit("plan", *args, cwd=tmp_path, env={"GRIT_KEYS": str(tmp_path / "none"), "GEMINI_API_KEY": ""})
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr
    assert (tmp_path / "busy" / "notes.txt").exists()


def test_tampered_plan_is_rejected(tmp_path, no_keys, ycb_dir):
    out = run_plan(PlanOptions(mesh=ycb_dir / "062_dice.obj", out=tmp_path / "o")).out
    plan = json.loads((out / "plan.json").read_text())
    plan["approach"] = [1.0, 0.0, 0.0]
    (tmp_path / "bad.json").write_text(json.dumps(plan))
    with pytest.raises(GritError, match="not the \\+z axis"):
        load_plans(tmp_path / "bad.json")
    # NaN passed every comparison of the checks (NaN > 1e-4 is False) and reached the env as a pose
    for key, value in (("wrist_quat_wxyz", [float("nan"), 0.0, 0.0, 1.0]), ("approach", [float("nan")] * 3)):
        bad = json.loads((out / "plan.json").read_text())
        bad[key] = value
        (tmp_path / "nan.json").write_text(json.dumps(bad))
        with pytest.raises(GritError, match="must be a unit"):
            load_plans(tmp_path / "nan.json")
