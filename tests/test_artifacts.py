import json
import os
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest

from grit_cli import artifacts as A
from grit_cli.errors import GritError


def _make_artifact(folder, config=None):
    folder.mkdir(parents=True, exist_ok=True)
    with h5py.File(folder / "objects.h5", "w") as f:
        A.h5_stamp(f, A.ASSETS)
        f.create_dataset("x", data=np.arange(10.0))
    return A.write_manifest(folder, A.ASSETS, config or {"a": 1}, {"../in": "abc"})


def test_manifest_round_trip(tmp_path):
    m = _make_artifact(tmp_path / "set")
    back = A.read_manifest(tmp_path / "set", A.ASSETS)
    assert back == m
    assert back.outputs == {"objects.h5": A.sha256_file(tmp_path / "set" / "objects.h5")}
    assert back.command and back.grit_version and back.created
    assert A.up_to_date(tmp_path / "set", A.ASSETS, {"a": 1}, {"../in": "abc"})
    assert not A.up_to_date(tmp_path / "set", A.ASSETS, {"a": 2}, {"../in": "abc"})
    assert not A.up_to_date(tmp_path / "set", A.ASSETS, {"a": 1}, {"../in": "changed"})
    (tmp_path / "set" / "objects.h5").write_bytes(b"tampered")
    assert not A.up_to_date(tmp_path / "set", A.ASSETS, {"a": 1}, {"../in": "abc"})


def test_schema_mismatch_is_one_sentence(tmp_path):
    _make_artifact(tmp_path / "ycb")
    data = json.loads((tmp_path / "ycb" / "manifest.json").read_text())
    data["schema"] = 99
    (tmp_path / "ycb" / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(GritError) as e:
        A.read_manifest(tmp_path / "ycb", A.ASSETS)
    msg = e.value.message
    assert "ycb was written by grit assets with schema 99; this grit reads schema 1: rerun grit assets" in msg
    assert "\n" not in msg and e.value.exit_code == 2


def test_missing_and_truncated_files(tmp_path):
    with pytest.raises(GritError, match="does not exist"):
        A.read_manifest(tmp_path / "nope", A.ASSETS)
    with pytest.raises(GritError, match="does not exist"):
        A.open_h5(tmp_path / "nope.h5", A.ASSETS)
    _make_artifact(tmp_path / "s")
    (tmp_path / "s" / "objects.h5").unlink()
    with pytest.raises(GritError, match="objects.h5 is missing"):
        A.read_manifest(tmp_path / "s", A.ASSETS)
    full = tmp_path / "full.h5"
    with h5py.File(full, "w") as f:
        A.h5_stamp(f, A.ASSETS)
        f.create_dataset("x", data=np.random.rand(20000))
    cut = tmp_path / "cut.h5"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 3])
    with pytest.raises(GritError, match="not a readable HDF5 file .*rerun grit assets"):
        A.open_h5(cut, A.ASSETS)
    A.open_h5(full, A.ASSETS).close()


def test_h5_contract_checked(tmp_path):
    p = tmp_path / "x.h5"
    with h5py.File(p, "w") as f:
        A.h5_stamp(f, A.EVAL)
    with pytest.raises(GritError, match="written by grit eval, not grit assets"):
        A.open_h5(p, A.ASSETS)
    with h5py.File(p, "w") as f:
        f.attrs["grit_artifact"] = "assets"
        f.attrs["grit_schema"] = 7
    with pytest.raises(GritError, match="schema 7; this grit reads schema 1"):
        A.open_h5(p, A.ASSETS)


def test_failed_write_leaves_nothing(tmp_path):
    final = tmp_path / "out.json"
    with pytest.raises(RuntimeError):
        with A.atomic_path(final) as tmp:
            tmp.write_text('{"half":')
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):
        with A.atomic_dir(tmp_path / "set") as d:
            (d / "objects.h5").write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_killed_write_leaves_no_artifact(tmp_path):
    """A process killed half-way through a write leaves no artifact; the next run cleans its temp."""
    script = textwrap.dedent(f"""
        import os, signal, time
        from grit_cli import artifacts as A
        with A.atomic_dir({str(tmp_path / "set")!r}) as d:
            (d / "objects.h5").write_text("half")
            print("writing", flush=True)
            time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "writing"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    assert not (tmp_path / "set").exists()
    leftovers = list(tmp_path.iterdir())
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".set.tmp-")
    assert A.clean_stale_tmp(tmp_path) == 1
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_replaces_existing(tmp_path):
    _make_artifact(tmp_path / "set", {"v": 1})
    with A.atomic_dir(tmp_path / "set") as d:
        (d / "new.txt").write_text("x")
    assert sorted(p.name for p in (tmp_path / "set").iterdir()) == ["new.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["set"]


def test_killed_swap_puts_the_old_artifact_back(tmp_path):
    """A kill between the swap's two renames (old moved aside, new not yet in place) loses nothing:
    the next run's cleanup moves the old folder back instead of deleting it as a stale temporary."""
    _make_artifact(tmp_path / "set", {"v": 1})
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    pid = int(dead.stdout)
    os.replace(tmp_path / "set", tmp_path / f".set.old-{pid}-0123abcd")
    (tmp_path / f".set.tmp-{pid}-4567cdef").mkdir()  # the new one, not swapped in
    assert A.clean_stale_tmp(tmp_path) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["set"]
    assert A.read_manifest(tmp_path / "set", A.ASSETS).config == {"v": 1}
    # killed after the second rename: the new folder is in place, the old one is the stale copy
    os.replace(tmp_path / "set", tmp_path / f".set.old-{pid}-89abcdef")
    (tmp_path / "set").mkdir()
    (tmp_path / "set" / "new.txt").write_text("x")
    assert A.clean_stale_tmp(tmp_path) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["set"]
    assert [p.name for p in (tmp_path / "set").iterdir()] == ["new.txt"]


def test_output_folder_of_something_else_is_refused_and_kept(tmp_path):
    other = tmp_path / "photos"
    other.mkdir()
    (other / "holiday.jpg").write_text("precious")
    with pytest.raises(GritError, match="holds files that are not an earlier object set"):
        with A.atomic_dir(other, A.ASSETS) as d:
            (d / "objects.h5").write_text("new")
    assert [p.name for p in tmp_path.iterdir()] == ["photos"]
    assert (other / "holiday.jpg").read_text() == "precious"
    f = tmp_path / "notes.txt"
    f.write_text("keep")
    with pytest.raises(GritError, match="is a file, not a folder"):
        A.check_replaceable(f, A.EVAL)
    assert f.read_text() == "keep" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "photos"]
    # a folder written by another stage is not ours either, however official it looks
    _make_artifact(tmp_path / "run", {"v": 1})
    with pytest.raises(GritError, match="not an earlier evaluation"):
        A.check_replaceable(tmp_path / "run", A.EVAL)
    # new, empty, or an earlier artifact of the same kind: fine
    (tmp_path / "empty").mkdir()
    for ok in (tmp_path / "new", tmp_path / "empty", tmp_path / "run"):
        A.check_replaceable(ok, A.ASSETS)
    A.check_replaceable(other, "holiday.jpg")


def test_well_formed_but_inconsistent_artifacts_are_one_sentence(tmp_path):
    """A valid stamp or valid JSON with the wrong content says which file and what to rerun."""
    from test_eval_support import write_box_set

    from grit_cli.assets.objectset import load_object_set
    from grit_cli.rl.checkpoint import grit_info
    from grit_cli.rl.metrics import read_metrics
    from grit_cli.rl.run_dir import RunDir

    for bad in ("[]", "null", '"manifest"'):
        (tmp_path / "m").mkdir(exist_ok=True)
        (tmp_path / "m" / "manifest.json").write_text(bad)
        with pytest.raises(GritError, match="is not a valid manifest"):
            A.read_manifest(tmp_path / "m", A.ASSETS)
    # an object set whose object lost its hulls, or whose mass is NaN
    for damage, message in (("hulls", "Key|hulls"), ("mass", "mass nan")):
        folder = write_box_set(tmp_path / damage, [("box_a", "other")])
        with h5py.File(folder / "objects.h5", "a") as f:
            g = f["objects/box_a"]
            if damage == "hulls":
                del g["hulls"]
            else:
                g.attrs["mass"] = float("nan")
        with pytest.raises(GritError, match=f"objects.h5 is incomplete or inconsistent .*({message})"):
            load_object_set(folder)["box_a"]
    # a metrics file with the stamp and no columns; a config that is a list; a checkpoint's iteration as text
    with h5py.File(tmp_path / "metrics.h5", "w") as f:
        A.h5_stamp(f, A.TEACHER)
    with pytest.raises(GritError, match="metrics.h5 is incomplete or inconsistent"):
        read_metrics(tmp_path / "metrics.h5")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("[]")
    with pytest.raises(GritError, match="is a JSON list, not a run's config"):
        RunDir(tmp_path / "run").read_config()
    with pytest.raises(GritError, match="iteration is 'eleven', not a number"):
        grit_info({"iter": "eleven", "infos": {}})
