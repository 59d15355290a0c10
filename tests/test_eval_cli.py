"""grit eval end to end on the CPU: a tiny trained teacher on a box, report, video, shards, plans, errors."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import ROOT, run_grit
from test_eval_support import write_box_set

from grit_cli.errors import GritError
from grit_cli.eval import (
    EvalConfig,
    EvalOptions,
    ProtocolConfig,
    read_trials,
    run_compare,
    run_eval,
    run_merge,
)
from grit_cli.eval.config import VideoConfig

TEMPLATES = ROOT / "taxonomies" / "shadow_hand"
SHORT = [
    "episode.grasp_time=0.5",
    "episode.lift_time=0.25",
    "episode.hold_time=0.25",
    "episode.success_hold=0.25",
    # the shard test compares every float of every trial with the whole evaluation's: noslip (the default)
    # grows the last-bit noise of a batch of another size into millimetres of one trial's lift height
    "physics.noslip_iterations=0",
]
SMALL = ["--set", "protocol.directions=2", "--set", "protocol.trials=2", "--num-envs", "2"]


@pytest.fixture(scope="module")
def home(menagerie_root, tmp_path_factory) -> Path:
    """GRIT_HOME with objects/boxes (one box) and runs/tiny, a teacher trained for one iteration on it."""
    home = tmp_path_factory.mktemp("home")
    write_box_set(home / "objects" / "boxes", [("box_a", "packed_goods_drink_bread")])
    r = run_grit(
        "train-teacher",
        "--objects",
        "boxes",
        "--templates",
        str(TEMPLATES),
        "--taxonomy",
        "power_sphere,tripod",
        "--num-envs",
        "2",
        "--device",
        "cpu",
        "--name",
        "tiny",
        "--iterations",
        "1",
        "--quiet",
        "--set",
        "ppo.num_steps_per_env=8",
        "--set",
        "network.actor_hidden_dims=[32,32]",
        "--set",
        "network.critic_hidden_dims=[32,32]",
        cwd=home,
        env={"GRIT_HOME": str(home)},
    )
    assert r.returncode == 0, r.stderr
    return home


def eval_cli(home: Path, *args: str):
    task = [x for s in SHORT for x in ("--task-set", s)]
    return run_grit("eval", *args, *task, cwd=home, env={"GRIT_HOME": str(home)})


@pytest.fixture(scope="module")
def full_eval(home):
    r = eval_cli(
        home,
        "runs/tiny",
        "--objects",
        "boxes",
        *SMALL,
        "--video",
        "1",
        "--set",
        "video.width=160",
        "--set",
        "video.height=120",
        "--set",
        "video.shadows=false",
        "--json",
        "--quiet",
    )
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture()
def at_home(home, monkeypatch) -> Path:
    """Run grit eval in-process as the CLI does, in GRIT_HOME."""
    monkeypatch.setenv("GRIT_HOME", str(home))
    monkeypatch.chdir(home)
    return home


def opts(**kw) -> EvalOptions:
    """The options the CLI calls of this file pass (relative paths, resolved in GRIT_HOME)."""
    base = dict(
        run="runs/tiny",
        objects="boxes",
        num_envs=2,
        task_set=tuple(SHORT),
        config=EvalConfig(protocol=ProtocolConfig(directions=2, trials=2)),
    )
    base.update(kw)
    return EvalOptions(**base)


def test_eval_of_a_trained_teacher_writes_the_report(home, full_eval):
    s = full_eval
    folder = home / s["folder"]
    assert s["mode"] == "all" and s["taxonomies"] == ["power_sphere", "tripod"] and s["trials"] == 8
    assert s["policy"]["kind"] == "train-teacher" and s["policy"]["formulation"] == "grit"
    assert s["timing"]["trials_per_s"] > 0 and s["timing"]["num_envs"] == 2
    t = read_trials(folder / "trials.h5")
    assert len(t) == 8 and set(t.label("taxonomy")) == {"power_sphere", "tripod"}
    pairs = sorted(zip(t["direction"].tolist(), t["trial"].tolist(), strict=True))
    assert pairs == sorted([(d, i) for d in (0, 1) for i in (0, 1)] * 2)
    assert t.attrs["success_rule"]["hold"] == 0.25  # the --task-set override is what was measured
    for f in (
        "report.md",
        "summary.json",
        "success_table.json",
        "tables/taxonomy_category.md",
        "tables/finger_groups.csv",
        "plots/taxonomy_category.png",
        "manifest.json",
    ):
        assert (folder / f).is_file(), f
    assert "held 0.25 s" in (folder / "tables" / "success_by_category.md").read_text()


def test_video_is_written_and_readable_with_the_taxonomy_on_screen(home, full_eval):
    (v,) = full_eval["videos"]
    folder = home / full_eval["folder"]
    frames = iio.imread(folder / v["file"])
    t = read_trials(folder / "trials.h5")
    row = int(
        np.flatnonzero(
            (t["direction"] == v["direction"])
            & (t["trial"] == v["trial"])
            & (t.label("taxonomy") == v["taxonomy"])
        )[0]
    )
    assert frames.shape == (int(t["length"][row]), 120, 160, 3) == (v["frames"], 120, 160, 3)
    band, scene = frames[0, :14, :60].astype(float), frames[0, 60:, :].astype(float)
    assert (band > 200).any() and band.mean() < scene.mean()  # white text on the dark caption band
    assert v["taxonomy"] in ("power_sphere", "tripod") and (
        "Power Sphere" in v["caption"] or "Tripod" in v["caption"]
    )


def test_second_run_is_skipped_and_shards_merge(at_home, full_eval):
    video = VideoConfig(width=160, height=120, shadows=False)
    again = run_eval(opts(video=1, config=EvalConfig(ProtocolConfig(directions=2, trials=2), video)))
    assert again.get("skipped") is True and again["folder"] == full_eval["folder"]
    shards = [run_eval(opts(shard=f"{i}/2")) for i in (0, 1)]
    assert [s["trials"] for s in shards] == [4, 4]
    assert [Path(s["folder"]).name for s in shards] == ["boxes_all_shard-0-of-2", "boxes_all_shard-1-of-2"]
    merged = run_merge([Path(s["folder"]) for s in shards], out=Path("merged/boxes_all"))
    assert merged["trials"] == 8 and merged["shard"] is None
    t, full = (
        read_trials(Path(merged["folder"]) / "trials.h5"),
        read_trials(Path(full_eval["folder"]) / "trials.h5"),
    )
    assert (t["index"] == np.arange(8)).all()
    for k in ("object", "taxonomy", "direction", "trial"):
        assert (t[k] == full[k]).all()
    # the shards ran each trial as the whole evaluation did: same start, same outcome, every column (a
    # float may differ in its last bits in a batch of another size: lift_height by 0.4 um of 6.4 mm)
    for k in full.columns:
        if k in ("world",):
            continue
        if t[k].dtype.kind == "f":
            np.testing.assert_allclose(t[k], full[k], rtol=1e-4, atol=1e-6, equal_nan=True, err_msg=k)
        else:
            assert np.array_equal(t[k], full[k]), k
    with pytest.raises(GritError, match="shard 1/2 is missing"):
        run_merge([Path(shards[0]["folder"])])
    cmp = run_compare(
        [Path("runs/tiny"), Path(merged["folder"])], at_home / "cmp", objects="boxes", mode_name="all"
    )
    assert "paper: RDG" in cmp["table"] and (at_home / "cmp" / "compare.csv").exists()
    assert cmp["runs"][0]["folder"] == full_eval["folder"]  # a run folder finds its evaluation


def test_planned_taxonomy_per_object(at_home):
    plan = {
        "schema": 1,
        "taxonomy": {"id": 14, "name": "Tripod", "slug": "tripod"},
        "wrist_quat_wxyz": [1, 0, 0, 0],
        "approach": [0, 0, 1],
        "candidate": 0,
        "backend": "offline",
        "model": "",
        "rationale": "",
        "raw": "",
        "task": "",
        "image": None,
        "created": "",
    }
    (at_home / "plans.json").write_text(json.dumps({"schema": 1, "plans": {"box_a": plan}}))
    s = run_eval(opts(plan=Path("plans.json"), taxonomy=()))
    assert s["mode"] == "plan" and s["taxonomies"] == ["tripod"] and s["trials"] == 4
    (at_home / "plans.json").write_text(json.dumps({"schema": 1, "plans": {"box_b": plan}}))
    with pytest.raises(GritError, match="has no plan for object 'box_a'"):
        run_eval(opts(plan=Path("plans.json"), taxonomy=(), force=True))


def test_missing_policy_or_object_set_is_one_sentence(home, at_home):
    r = eval_cli(home, "runs/nothing", "--objects", "boxes")
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = eval_cli(home, "scripted:reach-close", "--objects", "nowhere", "--templates", str(TEMPLATES))
    assert r.returncode == 2 and "nowhere" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    for bad, msg in (
        (dict(shard="2/2"), "i/n"),
        (dict(taxonomy=("all", "tripod")), "alone"),
        (dict(num_envs=0, only=("box_z",)), "no object 'box_z'"),
        (dict(taxonomy=("20",)), "no template 'writing_tripod'"),
        (dict(run="scripted:nope"), "unknown scripted policy"),
    ):
        with pytest.raises(GritError, match=msg):
            run_eval(opts(**bad))


def test_out_never_replaces_a_folder_or_file_of_something_else(at_home, full_eval):
    photos = at_home / "photos"
    photos.mkdir(exist_ok=True)
    (photos / "holiday.jpg").write_text("precious")
    (at_home / "notes.txt").write_text("keep")
    with pytest.raises(GritError, match="holds files that are not an earlier evaluation"):
        run_eval(opts(out=photos, force=True))
    with pytest.raises(GritError, match="is a file, not a folder"):
        run_eval(opts(out=at_home / "notes.txt", force=True))
    shards = [Path(run_eval(opts(shard=f"{i}/2"))["folder"]) for i in (0, 1)]
    with pytest.raises(GritError, match="not an earlier evaluation"):
        run_merge(shards, out=at_home / "runs" / "tiny")
    assert [p.name for p in photos.iterdir()] == ["holiday.jpg"]
    assert (at_home / "notes.txt").read_text() == "keep"
    assert (at_home / "runs" / "tiny" / "config.json").exists()
    assert not [p for p in at_home.iterdir() if ".tmp-" in p.name or ".old-" in p.name]
    # a shard whose summary is valid JSON of the wrong shape is one sentence, not a crash
    import shutil

    copies = [at_home / "copies" / f.name for f in shards]
    for f, c in zip(shards, copies, strict=True):
        shutil.copytree(f, c, dirs_exist_ok=True)
    (copies[1] / "summary.json").write_text("[]")
    with pytest.raises(GritError, match="is not an evaluation summary"):
        run_merge(copies, out=at_home / "copies" / "merged")
    # an earlier evaluation is replaced as before
    again = run_eval(opts(out=Path(full_eval["folder"]), force=True))
    assert again["trials"] == full_eval["trials"]


def test_a_checkpoint_with_nan_weights_is_refused(home, tmp_path):
    import shutil

    import torch

    from grit_cli.rl.policy import load_policy

    run = tmp_path / "nan_run"
    shutil.copytree(home / "runs" / "tiny", run)
    ck = sorted((run / "checkpoints").glob("model_*.pt"))[-1]
    data = torch.load(ck, weights_only=False)
    key = next(k for k, v in data["actor_state_dict"].items() if "weight" in k and v.is_floating_point())
    data["actor_state_dict"][key][0, 0] = float("nan")
    torch.save(data, ck)
    with pytest.raises(GritError, match="holds NaN or infinite weights"):
        load_policy(run)
