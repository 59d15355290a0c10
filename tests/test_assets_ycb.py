"""grit assets on real YCB scans (shared data): a few objects at default parameters, dropped on a table.

The full 30-object build and its drop results are in BENCHMARKS.md; this keeps the suite fast.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_grit

PICK = ("062_dice", "048_hammer", "011_banana")  # a small cube, a long tool, a curved fruit


@pytest.fixture(scope="module")
def ycb_set(ycb_dir, tmp_path_factory):
    home = tmp_path_factory.mktemp("ycb")
    args = ["assets", "--from", str(ycb_dir), "--json", "--quiet"]
    for n in PICK:
        args += ["--only", n]
    r = run_grit(*args, env={"GRIT_HOME": str(home)})
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), json.loads((ycb_dir / "manifest.json").read_text())


def test_ycb_objects_rest_on_the_table(ycb_set):
    summary, _ = ycb_set
    assert summary["failed"] == 0 and summary["objects"] == len(PICK)
    for row in summary["rows"]:
        assert row["settled"], row
        assert row["drop_speed"] < 0.01 and row["drop_sink_mm"] < 2.0
        assert row["max_hull_vertices"] <= 64


def test_ycb_metadata_and_geometry(ycb_set, ycb_dir):
    import trimesh

    from grit_cli.assets.objectset import load_object_set

    summary, manifest = ycb_set
    entries = {e["file"].rsplit(".", 1)[0]: e for e in manifest["objects"]}
    s = load_object_set(summary["folder"])
    assert s.name == "ycb" and sorted(s.names) == sorted(PICK)
    for a in s:
        e = entries[a.name]
        assert a.category == e["category"]  # YCB's "other" (the dice) is kept as the manifest says
        assert a.mass == pytest.approx(e["mass_kg"])
        # the hulls hug the scan: the scan, moved into the object frame, has the hulls' extents,
        # up to the solid's inflation on both sides (offset_cells of the remesh grid)
        scan = trimesh.load(ycb_dir / e["file"], force="mesh")
        scan.apply_transform(a.source_transform)
        inflation = 2e-3 * a.quality["remesh_offset_mm"]
        assert np.all(a.extents >= scan.extents - 1e-3)
        assert np.all(a.extents <= scan.extents + inflation + 1.5e-3)
        assert sorted(scan.extents) == pytest.approx(sorted(e["extent_m"]), rel=0.1)
        assert a.quality["surface_error_mean_mm"] < a.quality["remesh_offset_mm"] + 1.5
        assert 0.9 < a.quality["volume_ratio"] < 1.6
        # the surface samples lie on the object: their grid distance is about zero
        d, _ = a.grid.query(a.surface_points)
        assert np.percentile(d, 95) < 0.5 * a.grid.spacing
