"""grit assets: the builtin set builds, broken meshes fail alone, the set round-trips through HDF5."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import run_grit

# Small but real parameters: every stage runs, on coarser grids and a shorter CoACD search.
FAST = [
    "--set", "remesh.resolution=48",
    "--set", "remesh.target_faces=800",
    "--set", "coacd.mcts_iterations=20",
    "--set", "coacd.mcts_nodes=10",
    "--set", "coacd.max_convex_hull=8",
    "--set", "grid.resolution=16",
    "--set", "surface_points=256",
]  # fmt: skip


@pytest.fixture(scope="module")
def builtin_set(tmp_path_factory) -> Path:
    home = tmp_path_factory.mktemp("home")
    r = run_grit("assets", "--json", "--quiet", *FAST, env={"GRIT_HOME": str(home)})
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["failed"] == 0, summary["failures"]
    return Path(summary["folder"])


def _convex_and_small(v: np.ndarray, f: np.ndarray) -> bool:
    m = trimesh.Trimesh(v, f, process=False)
    n = m.face_normals
    off = np.einsum("ij,ij->i", n, v[f[:, 0]])
    return len(v) <= 64 and m.is_volume and bool((v @ n.T - off <= 1e-7).all())


def test_builtin_set_builds_and_rests(builtin_set):
    from grit_cli.assets.builtin import OBJECTS
    from grit_cli.assets.objectset import load_object_set

    s = load_object_set(builtin_set)
    assert sorted(s.names) == sorted(OBJECTS)
    assert set(s.categories) == {"fruit_vegetable", "household_utensil_tool", "packed_goods_drink_bread"}
    for a in s:
        assert a.hulls and all(_convex_and_small(v, f) for v, f in a.hulls), a.name
        assert a.surface_points.shape == (256, 3) and a.grid.distance.shape == (16, 16, 16)
        assert abs(a.mass - OBJECTS[a.name][2]) < 1e-9
        assert np.all(a.inertia > 0) and abs(np.linalg.norm(a.inertia_quat) - 1) < 1e-6
        # origin at the COM of the hulls, resting on the table at rest_height
        lowest = min(v[:, 2].min() for v, _ in a.hulls)
        assert a.rest_height == pytest.approx(-lowest)
        assert a.quality["drop_settled"], (a.name, a.quality)
        # outward normals: a small step along the normal leaves the surface
        d_out, _ = a.grid.query(a.surface_points + 0.004 * a.surface_normals)
        assert np.median(d_out) > 0.002
    mug = s["mug"]
    assert mug.quality["hull_count"] >= 3  # a handle and a hollow body cannot be one convex hull
    assert (builtin_set / "meshes" / "mug" / "model.xml").exists()


def test_second_run_is_cached(builtin_set):
    home = builtin_set.parent.parent
    r = run_grit("assets", "--json", "--quiet", *FAST, env={"GRIT_HOME": str(home)})
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["skipped"] and summary["built"] == 0
    # a changed per-object parameter gives new cache keys: the object is built again
    friction = ["--set", "friction=[0.8, 0.005, 0.0001]", "--name", "friction"]
    r = run_grit(
        "assets", "--json", "--quiet", "--only", "orange", *FAST, *friction, env={"GRIT_HOME": str(home)}
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["built"] == 1


def test_split_and_mjcf(builtin_set):
    import mujoco

    from grit_cli.assets.objectset import load_object_set

    s = load_object_set(builtin_set)
    assert len(s.split("all")) == len(s) and len(s.split("test")) == 0
    a = s[0]
    m = mujoco.MjModel.from_xml_string(a.mjcf_xml(table=True))
    assert m.nmesh == len(a.hulls)
    assert m.body_mass[1] == pytest.approx(a.mass)
    spec = a.to_spec()
    assert spec.compile().nbody == 2


def test_hdf5_round_trip(builtin_set, tmp_path):
    from grit_cli.artifacts import ASSETS, write_manifest
    from grit_cli.assets.objectset import load_object_set, write_object_set

    s = load_object_set(builtin_set)
    assets = [dataclasses.replace(a, split="test" if i % 2 else "train") for i, a in enumerate(s)]
    out = tmp_path / "copy"
    out.mkdir()
    write_object_set(out / "objects.h5", "copy", assets, {"surface_points": 256})
    write_manifest(out, ASSETS, {}, {})
    t = load_object_set(out)
    assert t.names == s.names
    assert len(t.split("test")) == len(assets) // 2
    for a in assets:
        b = t[a.name]
        for field in dataclasses.fields(a):
            x, y = getattr(a, field.name), getattr(b, field.name)
            if field.name == "hulls":
                assert all(
                    np.array_equal(p, q) and np.array_equal(e, g) for (p, e), (q, g) in zip(x, y, strict=True)
                )
            elif field.name == "grid":
                assert np.array_equal(x.distance, y.distance) and np.array_equal(x.closest, y.closest)
                assert np.array_equal(x.origin, y.origin) and x.spacing == y.spacing
            elif isinstance(x, np.ndarray):
                assert np.array_equal(x, y), field.name
            else:
                assert x == y, field.name


def test_missing_or_foreign_set_is_one_sentence(tmp_path):
    from grit_cli.assets.objectset import load_object_set
    from grit_cli.errors import GritError

    with pytest.raises(GritError, match="does not exist"):
        load_object_set(tmp_path / "nope")
    (tmp_path / "half").mkdir()
    with pytest.raises(GritError, match="no manifest.json"):
        load_object_set(tmp_path / "half")


def _write_obj(path: Path, v, f) -> None:
    lines = [f"v {x} {y} {z}" for x, y, z in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def test_broken_meshes_fail_alone(tmp_path):
    src = tmp_path / "meshes"
    src.mkdir()
    box = trimesh.creation.box([0.06, 0.04, 0.03])
    box.export(src / "good_box.obj")
    v = np.array(box.vertices)
    v[3] = np.nan
    _write_obj(src / "nan_box.obj", v, box.faces)
    (src / "empty.obj").write_text("")
    flat = np.array([[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0], [0, 0.05, 0]], float)
    _write_obj(src / "flat.obj", flat, [[0, 1, 2], [0, 2, 3]])
    (src / "manifest.json").write_text(json.dumps({"objects": [
        {"file": "good_box.obj", "category": "packed_goods_drink_bread", "mass_kg": 0.2},
        {"file": "missing.obj", "category": "other"},
    ]}))  # fmt: skip
    r = run_grit("assets", "--from", str(src), "--json", "--quiet", *FAST, env={"GRIT_HOME": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    reasons = {f["name"]: f["reason"] for f in summary["failures"]}
    assert set(reasons) == {"nan_box", "empty", "flat", "missing"}
    assert "NaN" in reasons["nan_box"]
    assert "empty file" in reasons["empty"]
    assert "zero volume" in reasons["flat"]
    assert "not found" in reasons["missing"]
    assert [row["name"] for row in summary["rows"]] == ["good_box"]
    from grit_cli.assets.objectset import load_object_set

    s = load_object_set(summary["folder"])
    assert s.names == ["good_box"] and s[0].mass == pytest.approx(0.2)
    assert s[0].extents == pytest.approx([0.06, 0.04, 0.03], abs=3e-3)  # kept resting on its largest face
    # a human-readable run shows the failures in the table
    r = run_grit("assets", "--from", str(src), *FAST, env={"GRIT_HOME": str(tmp_path)})
    assert "nan_box" in r.stdout and "FAILED" in r.stdout


def test_bad_usage_is_exit_2(tmp_path):
    r = run_grit("assets", "--from", str(tmp_path / "nowhere"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "not a folder" in r.stderr
    r = run_grit("assets", "--source", "objaverse", env={"GRIT_HOME": str(tmp_path)})
    assert r.returncode == 2 and "--registry" in r.stderr
    r = run_grit("assets", "--set", "coacd.treshold=0.1", env={"GRIT_HOME": str(tmp_path)})
    assert r.returncode == 2 and "coacd.threshold" in r.stderr


@pytest.mark.slow
def test_hulls_load_in_mujoco_warp(builtin_set):
    """The environment simulates with MuJoCo Warp: its convex collision must accept every hull."""
    import mujoco
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    import mujoco_warp as mjw

    from grit_cli.assets.objectset import load_object_set

    s = load_object_set(builtin_set)
    picks = ["mug", "plate", "banana"]
    parts = [s[n].body_xml(pos=(0.3 * i, 0.0, s[n].rest_height + 0.005)) for i, n in enumerate(picks)]
    xml = (
        "<mujoco><asset>" + "".join(a for a, _ in parts) + "</asset><worldbody>"
        '<geom type="plane" size="2 2 0.01"/>' + "".join(b for _, b in parts) + "</worldbody></mujoco>"
    )
    m = mujoco.MjModel.from_xml_string(xml)
    with wp.ScopedDevice("cpu"):
        mw = mjw.put_model(m)
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        dw = mjw.put_data(m, d, nworld=1, nconmax=2000, njmax=6000)
        for _ in range(500):
            mjw.step(mw, dw)
        qpos, qvel = dw.qpos.numpy()[0], dw.qvel.numpy()[0]
    for i, n in enumerate(picks):
        assert qpos[7 * i + 2] == pytest.approx(s[n].rest_height, abs=1e-3), n
        assert np.linalg.norm(qvel[6 * i : 6 * i + 3]) < 0.01, n


def _children(pid: int) -> set[int]:
    """Every descendant of pid, from /proc."""
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for t in Path(f"/proc/{p}/task").glob("*/children"):
            kids = {int(k) for k in t.read_text().split()}
            todo += list(kids - out)
            out |= kids
    return out


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc to find the workers")
def test_killed_assets_leaves_no_worker_behind(ycb_dir, tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "grit_cli", "assets", "--from", str(ycb_dir), "--only", "006_mustard_bottle",
           "--only", "035_power_drill", "--jobs", "2", "--quiet"]  # fmt: skip
    p = subprocess.Popen(cmd, cwd=tmp_path, env={**os.environ, "GRIT_HOME": str(tmp_path)})
    kids: set[int] = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(kids) < 3 and p.poll() is None:  # 2 workers + resource tracker
        kids = _children(p.pid)
        time.sleep(0.2)
    assert p.poll() is None and len(kids) >= 2, "the build ended before its workers could be seen"
    time.sleep(1.0)
    kids = _children(p.pid)
    p.send_signal(signal.SIGKILL)
    p.wait()
    deadline = time.monotonic() + 15
    alive = kids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = {k for k in alive if Path(f"/proc/{k}").exists() and "Z" not in _state(k)}
    assert not alive, f"orphans left running: {sorted(alive)}"


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return "Z"
