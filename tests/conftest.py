"""Shared fixtures: the offline data in ../shared/data.

Absent data skips its tests with the reason, except under GRIT_REQUIRE_DATA=1 (pipelines/test.sh, the CI
command, sets it): there a missing data set fails the suite instead of silently skipping 90 tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("GRIT_SHARED", ROOT.parent / "shared")) / "data"

if (SHARED_DATA / "menagerie").is_dir():
    os.environ.setdefault("MENAGERIE_ROOT", str(SHARED_DATA / "menagerie"))
os.environ.setdefault("MUJOCO_GL", "egl")
# compiled scenes go to a per-session folder, never the user's ~/.cache/grit; warp's kernels stay in its
# own default folder (a fresh kernel cache costs minutes of compile)
if "GRIT_CACHE" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ.setdefault("WARP_CACHE_PATH", str(Path.home() / ".cache" / "warp"))
    os.environ["GRIT_CACHE"] = tempfile.mkdtemp(prefix="grit-test-cache-")
    atexit.register(shutil.rmtree, os.environ["GRIT_CACHE"], True)


REQUIRE_DATA = os.environ.get("GRIT_REQUIRE_DATA", "") not in ("", "0")


def missing(reason: str):
    """Skip (a developer's partial checkout) or fail (CI) for absent test data."""
    if REQUIRE_DATA:
        pytest.fail(f"{reason}; GRIT_REQUIRE_DATA is set, so the suite needs it", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        missing(f"shared test data not found at {SHARED_DATA} (set GRIT_SHARED to the shared folder)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def ycb_dir(shared_data: Path) -> Path:
    d = shared_data / "ycb"
    if not (d / "manifest.json").exists():
        missing(f"YCB meshes not found at {d}")
    return d


@pytest.fixture(scope="session")
def menagerie_root(shared_data: Path) -> Path:
    d = shared_data / "menagerie"
    if not (d / "shadow_hand").is_dir():
        missing(f"Shadow Hand (MuJoCo Menagerie) not found at {d}")
    return d


@pytest.fixture
def grit_inproc(monkeypatch, capsys):
    """Run the `grit` entry point in this process (no interpreter start-up, ~5 s saved a call), for
    commands that end before any heavy work: returns (exit code, stdout, stderr)."""
    from grit_cli.cli.main import main

    def run(*args: str, cwd: Path | None = None):
        if cwd is not None:
            monkeypatch.chdir(cwd)
        capsys.readouterr()
        with pytest.raises(SystemExit) as e:
            main(list(args))
        out = capsys.readouterr()
        return e.value.code, out.out, out.err

    return run


@pytest.fixture
def env_fails_on_the_third_step(monkeypatch):
    """GraspEnv.step raises RuntimeError("the physics gave up") on its third call; returns the call log."""
    from grit_cli.task.env import GraspEnv

    step, calls = GraspEnv.step, []

    def fails(self, actions):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("the physics gave up")
        return step(self, actions)

    monkeypatch.setattr(GraspEnv, "step", fails)
    return calls


def scripted_tripod_action(env, t: int):
    """The reference grasp of the env tests: steps 0-24 bring the object's centre to the template's grasp
    centre (the mean of its engaged pads), later steps close the engaged joints 0.4 rad past q_ref."""
    import torch

    s, ft = env.state, env.features
    a = torch.zeros(env.num_envs, env.num_actions)
    if t < 25:
        centre = s.to_wrist(ft.palm_pos + ft.x_rel - s.wrist_pos)
        grasp = (env.cmd.p_ref * env.cmd.b[..., None]).sum(1) / env.cmd.b.sum(1, keepdim=True)
        a[:, :3] = ((centre - grasp) / env.cfg.action.wrist_pos_scale).clamp(-1, 1)
    else:
        goal = env.cmd.q_ref + 0.4 * env.cmd.joint_active.float()
        a[:, 7:] = ((goal - s.q) / env.cfg.action.joint_scale).clamp(-1, 1)
    return a


def run_grit(*args: str, cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run the real `grit` entry point in a subprocess and capture its output."""
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "grit_cli", *args], cwd=cwd, env=e, capture_output=True, text=True, timeout=600
    )


# Two small YCB objects built by the real assets code, once per test session (CoACD: ~15 s each here).
TINY_YCB = ("077_rubiks_cube", "005_tomato_soup_can")


def build_ycb_set(folder: Path, ycb_dir: Path, names: tuple[str, ...]) -> Path:
    """An object set folder with the YCB objects `names`, as `grit assets` lays it out (HDF5 + manifest)."""
    from grit_cli.artifacts import ASSETS, atomic_dir, write_manifest
    from grit_cli.assets.objectset import write_object_set
    from grit_cli.assets.prepare import ObjectOptions, prepare_object
    from grit_cli.assets.sources import scan_folder

    sources, _ = scan_folder(ycb_dir)
    chosen = [s for s in sources if s.name in names]
    assert len(chosen) == len(names), f"YCB meshes {names} not found in {ycb_dir}"
    assets = [prepare_object(s, ObjectOptions(drop_test=False)) for s in chosen]
    with atomic_dir(folder) as tmp:
        write_object_set(tmp / ASSETS.files[0], folder.name, assets, {})
        write_manifest(tmp, ASSETS, {"objects": list(names)})
    return folder


@pytest.fixture(scope="session")
def tiny_ycb_set(tmp_path_factory, ycb_dir) -> Path:
    """An object set folder with TINY_YCB."""
    return build_ycb_set(tmp_path_factory.mktemp("objects") / "tiny_ycb", ycb_dir, TINY_YCB)


def ray_to_bodies(m, d, bodies, start, direction) -> float:
    """Distance along a ray to the nearest colliding geom of `bodies` (ids), by MuJoCo's own ray tests."""
    import mujoco
    import numpy as np

    best = np.inf
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in bodies or not m.geom_contype[g]:
            continue
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            dist = mujoco.mj_rayMesh(m, d, g, start, direction)
        else:
            dist = mujoco.mju_rayGeom(
                d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g], start, direction, m.geom_type[g]
            )
        if dist >= 0:
            best = min(best, dist)
    return best
