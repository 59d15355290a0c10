"""The `grit` command's conventions: subcommands, exit codes, one-sentence errors, no tracebacks."""

import json
import os

import pytest
from conftest import run_grit

from grit_cli.errors import GritError

STAGES = ("assets", "templates", "train-teacher", "distill", "eval", "plan", "bench", "info")


def test_help_lists_subcommands():
    r = run_grit("--help")
    assert r.returncode == 0
    for s in STAGES:
        assert s in r.stdout


def test_the_command_line_loads_without_the_heavy_libraries():
    """Every `grit` call loads all subcommands' options; help and usage errors stay fast when none of them
    imports torch, MuJoCo or scipy (the configs live in torch-free modules)."""
    import subprocess
    import sys

    heavy = "{'torch', 'mujoco', 'scipy', 'warp'}"
    code = f"import sys, grit_cli.cli.main; print(sorted({heavy} & set(sys.modules)))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


@pytest.mark.parametrize("stage", [["train-teacher", "--device", "cpu"], ["eval", "scripted:zero"]])
def test_a_missing_object_set_fails_before_torch_loads(tmp_path, stage):
    """`grit train-teacher|eval --objects <typo>` answers in about a second: the set is checked before the
    trainer or the protocol (torch, MuJoCo) is imported."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom grit_cli.cli.main import main\n"
        f"try:\n    main({stage!r} + ['--objects', 'no_such_set'])\n"
        "except SystemExit as e:\n    print('exit', e.code)\n"
        "print(sorted({'torch', 'mujoco', 'warp'} & set(sys.modules)))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, "GRIT_HOME": str(tmp_path)})  # fmt: skip
    assert r.stdout.split("\n")[:2] == ["exit 2", "[]"], r.stdout + r.stderr
    assert "no_such_set does not exist" in r.stderr and "Traceback" not in r.stderr


def test_info_json(tmp_path):
    cache = tmp_path / "kernels"
    r = run_grit("info", "--json", env={"WARP_CACHE_PATH": str(cache)})
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["dependencies"]["mujoco"].startswith("4.")
    assert "cpu" in data["warp_devices"]
    assert set(data["artifacts"]) == {"objects", "taxonomies", "runs"}
    # the kernel cache a cluster job can ship, where WARP_CACHE_PATH put it
    kc = data["warp_kernel_cache"]
    assert kc["folder"].startswith(str(cache)) and kc["env"] == "WARP_CACHE_PATH" and kc["bytes"] >= 0
    # GRIT_CACHE holds the compiled scenes, and warp's kernels where WARP_CACHE_PATH names no folder
    grit_cache = tmp_path / "grit"
    r = run_grit("info", "--json", env={"WARP_CACHE_PATH": "", "GRIT_CACHE": str(grit_cache),
                                        "GRIT_WARP_COMPILE_THREADS": "3"})  # fmt: skip
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["warp_kernel_cache"]["folder"].startswith(str(grit_cache / "warp"))
    assert data["warp_kernel_cache"]["compile_threads"] == 3
    assert data["scene_cache"]["folder"] == str(grit_cache / "scenes") and data["scene_cache"]["files"] == 0


def test_bad_usage_exits_2_without_traceback():
    r = run_grit("no-such-stage")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "No such command" in r.stderr


@pytest.mark.parametrize("name", ["../escaped", "a/b", ".hidden", "", "x" * 101])
def test_names_that_would_escape_or_hide_are_refused(name):
    from grit_cli.paths import check_name

    with pytest.raises(GritError, match="run name"):
        check_name(name, "run")


def test_object_key_and_run_name_never_leave_their_folder(tmp_path, grit_inproc):
    src = tmp_path / "meshes"
    src.mkdir()
    (src / "cube.obj").write_text(
        "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    (src / "manifest.json").write_text(
        json.dumps({"objects": [{"file": "cube.obj", "key": "../../escaped"}]})
    )
    code, _, err = grit_inproc("assets", "--from", str(src), "--name", "mine", "-q", cwd=tmp_path)
    assert code == 2 and "object name '../../escaped'" in err and "Traceback" not in err
    assert not list(tmp_path.rglob("escaped*"))
    assert not (tmp_path / "objects" / "mine").exists()  # a failed first build leaves no empty set folder
    code, _, err = grit_inproc("train-teacher", "--objects", "mine", "--name", "../../out", "--device", "cpu")
    assert code == 2 and "run name '../../out'" in err, err
    assert not (tmp_path / "runs").exists() and not (tmp_path.parent / "out").exists()


def test_manifest_values_of_the_wrong_kind_are_one_sentence(tmp_path, grit_inproc):
    src = tmp_path / "meshes"
    src.mkdir()
    (src / "cube.obj").write_text(
        "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    for entry, message in (
        ({"mass_kg": "heavy"}, "cube's mass_kg must be kilograms (0-100), not 'heavy'"),
        ({"mass_kg": float("nan")}, "mass_kg must be kilograms"),
        ({"units": "furlongs"}, "units must be m, cm, mm or auto"),
    ):
        (src / "manifest.json").write_text(json.dumps({"objects": [{"file": "cube.obj", **entry}]}))
        code, _, err = grit_inproc("assets", "--from", str(src), "--name", "mine", "-q", cwd=tmp_path)
        assert code == 2 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "objects").exists() or not any((tmp_path / "objects").iterdir())


def test_a_file_where_a_folder_is_expected_and_the_reverse(tmp_path, grit_inproc):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("keep")
    for args, message in (
        (["train-teacher", "--config", "adir"], "config file adir is a folder"),
        (["templates", "--add", "adir", "--out", "tpl"], "--add adir is a folder"),
        (["templates", "--render", "adir"], "--render adir is a folder"),
        (["templates", "--hand", ""], "the hand is empty"),
        (["bench", "env", "--out", "adir"], "--out adir is a folder"),
        (["assets", "--from", "adir", "--out", "afile"], "--out afile is a file"),
        (["train-teacher", "--resume", "afile"], "afile is a file, not a run folder"),
        (
            ["distill", "--resume", "afile"],
            "afile is a file, not a run folder: give the folder grit distill wrote",
        ),
    ):
        code, _, err = grit_inproc(*args, cwd=tmp_path)
        assert code == 2 and message in err and "Traceback" not in err, (args, err)
        assert len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir", "afile"]  # nothing written
    assert not any((tmp_path / "adir").iterdir()) and (tmp_path / "afile").read_text() == "keep"


def test_a_kilometre_object_is_built_with_a_warning_and_a_flat_one_is_refused_by_plan_too(tmp_path):
    import trimesh

    src = tmp_path / "meshes"
    src.mkdir()
    trimesh.creation.box([1000.0, 800.0, 600.0]).export(src / "hangar.obj")
    (src / "manifest.json").write_text(json.dumps({"objects": [{"file": "hangar.obj", "units": "m"}]}))
    r = run_grit("assets", "--from", str(src), "--name", "big", "-q", "--set", "coacd.max_convex_hull=2",
                 "--set", "grid.resolution=16", "--set", "surface_points=256", cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "m across: no hand grasps that; check its units" in r.stderr and "hangar is 10" in r.stderr
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 0.05 0 0\nv 0.05 0.05 0\nv 0 0.05 0\nf 1 2 3\nf 1 3 4\n")
    r = run_grit("plan", "--mesh", str(flat), "--backend", "offline", "--out", "p", cwd=tmp_path)
    assert r.returncode == 2 and "zero volume" in r.stderr and not (tmp_path / "p").exists(), r.stderr
