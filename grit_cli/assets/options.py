"""Options of `grit assets`: the per-object ones (they make the cache key) and the set-level ones.

Per-object options are set with dotted keys, e.g. `--set coacd.threshold=0.08`,
`--set remesh.resolution=96`, `--set grid.margin=0.15`, `--set density=400`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

from grit_cli.config import at_least, positive


@dataclasses.dataclass(frozen=True)
class CoacdOptions:
    """CoACD parameters (defaults chosen by measurement on the 30 YCB scans; see BENCHMARKS.md)."""

    threshold: float = positive(0.08)
    """Concavity threshold: lower gives more, tighter hulls and a slower run."""
    max_convex_hull: int = at_least(24, -1)
    """Upper bound on hulls per object after merging (-1: no bound)."""
    resolution: int = positive(2000)
    """Surface samples CoACD uses to measure concavity."""
    mcts_iterations: int = positive(60)
    """Monte Carlo tree search iterations per cut."""
    mcts_nodes: int = positive(15)
    """Child nodes per search node."""
    mcts_max_depth: int = positive(3)
    """Search depth (cuts looked ahead)."""
    merge: bool = True
    """Merge adjacent hulls while the concavity stays under the threshold."""
    pca: bool = False
    """Align cutting planes with the principal axes first."""
    max_hull_vertices: int = positive(64)
    """At most this many vertices per hull (MuJoCo Warp collides small hulls much faster)."""
    seed: int = 0
    """Random seed of the tree search (same seed, same hulls)."""


@dataclasses.dataclass(frozen=True)
class GridOptions:
    """Closest-point grid around each object."""

    resolution: int = positive(48)
    """Nodes per axis (the same for every object of a set, so grids stack into one tensor)."""
    margin: float = 0.10
    """Meters the grid reaches beyond the object's largest extent, on every side."""


@dataclasses.dataclass(frozen=True)
class RemeshOptions:
    """How the watertight solid that CoACD cuts is made from the (possibly open) scan."""

    resolution: int = positive(128)
    """Signed-distance grid cells along the object's largest extent."""
    offset_cells: float = 0.6
    """Outward inflation in grid cells; 0.5 or more keeps walls thinner than a cell (scans of bowls)."""
    target_faces: int = positive(2000)
    """Faces after simplification: CoACD's run time grows with them."""


@dataclasses.dataclass(frozen=True)
class ObjectOptions:
    """Everything that changes an object's asset (and so its cache key)."""

    units: Literal["auto", "m", "cm", "mm"] = "auto"
    """Units of meshes without a manifest entry: auto, m, cm or mm."""
    density: float = positive(500.0)
    """kg/m^3, for objects whose mass the manifest does not give."""
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    """MuJoCo sliding, torsional and rolling friction of the object's geoms."""
    surface_points: int = positive(2048)
    """Surface samples (with normals) per object: the teacher's full object point cloud."""
    drop_test: bool = True
    """Simulate each object dropped onto a table for 2 s and record whether it comes to rest."""
    remesh: RemeshOptions = dataclasses.field(default_factory=RemeshOptions)
    coacd: CoacdOptions = dataclasses.field(default_factory=CoacdOptions)
    grid: GridOptions = dataclasses.field(default_factory=GridOptions)


@dataclasses.dataclass(frozen=True)
class AssetsOptions(ObjectOptions):
    """Options of `grit assets` (the per-object ones are inherited from ObjectOptions)."""

    source: Literal["builtin", "dir", "ycb", "objaverse"] = "builtin"
    """Where objects come from: the builtin procedural set, a folder (--from), YCB or Objaverse downloads."""
    from_dir: Path | None = None
    """A folder of meshes, optionally with a manifest.json of categories and masses."""
    name: str = ""
    """Name of the set: objects/<name>/ (default: builtin, the folder's name, ycb or robocasa)."""
    out_dir: Path | None = None
    """Folder that holds the sets (default: objects/ under the working directory or GRIT_HOME)."""
    jobs: int = 0
    """Objects built in parallel (0: one per CPU core)."""
    only: tuple[str, ...] = ()
    """Build only these objects (names), e.g. --only 025_mug --only 013_apple."""
    test_fraction: float = 0.0
    """Fraction of each category held out as the test split (manifest splits take precedence)."""
    split_seed: int = 0
    """Seed of the train/test split."""
    subset: str = "robocasa"
    """Objaverse subset (only robocasa is defined)."""
    registry: Path | None = None
    """Objaverse: the uid/category list (JSON or CSV) in RoboCasa's registry format."""
    download_dir: Path | None = None
    """Where downloads are kept (default ~/.cache/grit/<source>)."""
    base_url: str = ""
    """Mirror of the download server (default: the official YCB / Objaverse URLs)."""
    force: bool = False
    """Rebuild every object and rewrite the set even if nothing changed."""
