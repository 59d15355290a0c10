"""The compiled scene as an on-disk artifact, keyed by the content of everything it is built from.

`cached_scene(hand, objects, cfg)` returns `build_scene`'s result, from `<cache>/scenes/<key>.npz` when
one exists (paths.cache_dir(): $GRIT_CACHE, else ~/.cache/grit). The key hashes the hand (its
description and MJCF files), each object's collision data (hull vertices, mass, inertia), the physics
settings, MuJoCo's version and the source of the code that builds the scene, so any change to one of
them builds and writes a new entry. Grasp templates are not part of the compiled scene (the env reads
them at run time), so a template change reuses the entry. One file holds the master model (MuJoCo's
binary .mjb) and the per-object field rows; it is written to a temporary name and renamed, and an
unreadable entry (a truncated copy, an interrupted disk) is rebuilt with one warning.

Measured (BENCHMARKS.md, "Cold start"): the 30-object YCB scene compiles in about 0.6 s on the 2-core
machine and loads from the cache in a few milliseconds.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from grit_cli import console, paths
from grit_cli.artifacts import atomic_path, sha256_file, sha256_json
from grit_cli.hands.description import HandDescription
from grit_cli.sim import backend as _backend_module
from grit_cli.sim import scene as _scene_module
from grit_cli.sim.config import PhysicsConfig
from grit_cli.sim.scene import Scene, build_scene, scene_index

SCHEMA = 1
_MJB = "master.mjb"  # the name the binary model is read under (MuJoCo's in-memory file system)
# the code that decides what a compiled scene holds: a change to it invalidates every entry
_BUILD_CODE = (_scene_module.__file__, _backend_module.__file__)


def scene_key(hand: HandDescription, objects: Sequence, cfg: PhysicsConfig) -> str:
    """Content hash of what `build_scene(hand, objects, cfg)` reads."""
    from grit_cli.hands.model import __file__ as hand_model_code

    h = hashlib.sha256()
    h.update(sha256_json({
        "schema": SCHEMA,
        "mujoco": mujoco.__version__,
        "code": [sha256_file(f) for f in (*_BUILD_CODE, hand_model_code)],
        "hand": sha256_file(hand.path),
        "hand_sources": [sha256_file(f) for f in hand.source_files()],
        "physics": cfg,
    }).encode())  # fmt: skip
    for o in objects:
        h.update(o.name.encode() + b"\0")
        for x in (o.mass, o.inertia, o.inertia_quat):
            h.update(np.ascontiguousarray(x, dtype=np.float64).tobytes())
        for v, _f in o.hulls:
            h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes() + b"\1")
        h.update(b"\2")
    return h.hexdigest()


def cache_file(key: str) -> Path:
    return paths.cache_dir() / "scenes" / f"{key[:40]}.npz"


def _save(scene: Scene, path: Path) -> None:
    buf = np.zeros(mujoco.mj_sizeModel(scene.master), np.uint8)
    mujoco.mj_saveModel(scene.master, None, buf)
    meta = {"schema": SCHEMA, "nhull": scene.nhull, "object_names": list(scene.object_names)}
    arrays = {f"field.{k}": v for k, v in scene.fields.items()}
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:  # np.savez on a path would append .npz to the temporary name
            np.savez(f, master=buf, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8), **arrays)


def _load(path: Path, hand: HandDescription, cfg: PhysicsConfig) -> Scene:
    with np.load(path) as z:
        meta = json.loads(z["meta"].tobytes())
        if meta.get("schema") != SCHEMA:
            raise ValueError(f"schema {meta.get('schema')}, not {SCHEMA}")
        master = mujoco.MjModel.from_binary_path(_MJB, {_MJB: z["master"].tobytes()})
        fields = {k.removeprefix("field."): z[k] for k in z.files if k.startswith("field.")}
    return Scene(master=master, fields=fields, index=scene_index(master, hand), nhull=int(meta["nhull"]),
                 object_names=tuple(meta["object_names"]), physics=cfg)  # fmt: skip


def cached_scene(hand: HandDescription, objects: Sequence, cfg: PhysicsConfig | None = None) -> Scene:
    """`build_scene(hand, objects, cfg)`, read from the scene cache when an entry for these inputs exists."""
    cfg = cfg or PhysicsConfig()
    objects = list(objects)
    path = cache_file(scene_key(hand, objects, cfg))
    if path.is_file():
        try:
            scene = _load(path, hand, cfg)
            if scene.object_names == tuple(o.name for o in objects):
                return scene
            raise ValueError("it holds other objects")
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, json.JSONDecodeError) as e:
            console.warn(f"scene cache entry {path} is unreadable ({e.__class__.__name__}: {e}): "
                         "rebuilding it")  # fmt: skip
    scene = build_scene(hand, objects, cfg)
    try:
        _save(scene, path)
    except OSError as e:  # a read-only or full cache folder costs the next process a rebuild, nothing more
        console.warn(f"could not write the scene cache entry {path} ({e.strerror or e}): "
                     "continuing without it")  # fmt: skip
    return scene
