"""The builtin object set: procedural shapes of the paper's three categories, offline and reproducible.

Sizes and masses are those of the real objects they stand for (a 7.5 cm orange of 140 g, a 330 ml
can of 370 g, ...). Shapes are generated deterministically (fixed seeds), resting on z = 0, and
written as OBJ files with a manifest, so they go through exactly the pipeline of `--from DIR`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from grit_cli.artifacts import write_json_atomic
from grit_cli.assets.sources import ObjectSource, scan_folder

GENERATOR_VERSION = 2


def tube(center: np.ndarray, radius: np.ndarray, segments: int = 24) -> trimesh.Trimesh:
    """A closed tube along a polyline with per-point radii (parallel-transport frames, capped)."""
    c = np.asarray(center, float)
    r = np.asarray(radius, float)
    t = np.gradient(c, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = np.cross(t[0], [0.0, 0.0, 1.0] if abs(t[0][2]) < 0.9 else [1.0, 0.0, 0.0])
    n /= np.linalg.norm(n)
    ang = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    rings = []
    for i in range(len(c)):
        n = n - (n @ t[i]) * t[i]
        n /= np.linalg.norm(n)
        b = np.cross(t[i], n)
        rings.append(c[i] + r[i] * (np.cos(ang)[:, None] * n + np.sin(ang)[:, None] * b))
    v = np.concatenate(rings + [c[:1], c[-1:]])
    k, s = len(c), segments
    faces = []
    for i in range(k - 1):
        for j in range(s):
            a, b2 = i * s + j, i * s + (j + 1) % s
            faces += [[a, b2, b2 + s], [a, b2 + s, a + s]]
    cap0, cap1 = k * s, k * s + 1
    for j in range(s):
        faces.append([cap0, (j + 1) % s, j])
        faces.append([cap1, (k - 1) * s + j, (k - 1) * s + (j + 1) % s])
    m = trimesh.Trimesh(v, np.asarray(faces), process=True)
    if m.volume < 0:
        m.invert()
    return m


def bumpy(radii, bumps: float, seed: int, subdivisions: int = 4) -> trimesh.Trimesh:
    """An ellipsoid with smooth random bumps of relative height `bumps`."""
    rng = np.random.default_rng(seed)
    m = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = m.vertices
    w = rng.normal(size=(6, 3)) * 3.0
    phase = rng.uniform(0, 2 * np.pi, 6)
    noise = np.sin(v @ w.T + phase).mean(axis=1)
    m.vertices = v * (1.0 + bumps * noise)[:, None] * np.asarray(radii)
    return m


def _m3(mesh: trimesh.Trimesh):
    import manifold3d as m3

    return m3.Manifold(
        m3.Mesh(vert_properties=mesh.vertices.astype(np.float32), tri_verts=mesh.faces.astype(np.uint32))
    )


def _tm(man) -> trimesh.Trimesh:
    out = man.to_mesh()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=True)


def _cyl(r: float, h: float, z0: float = 0.0, sections: int = 40) -> trimesh.Trimesh:
    m = trimesh.creation.cylinder(radius=r, height=h, sections=sections)
    m.apply_translation([0, 0, z0 + h / 2])
    return m


def _box(x, y, z, at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.box([x, y, z])
    m.apply_translation([at[0], at[1], at[2] + z / 2])
    return m


def _union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    out = _m3(meshes[0])
    for m in meshes[1:]:
        out = out + _m3(m)
    return _tm(out)


def _arc(length: float, bend: float, k: int = 24) -> np.ndarray:
    s = np.linspace(-0.5, 0.5, k) * length
    return np.stack([s, bend * (1 - (2 * s / length) ** 2), np.zeros(k)], axis=1)  # lies on its side


# --- fruit_vegetable ---------------------------------------------------------------------------


def orange():
    return bumpy([0.038, 0.038, 0.036], 0.02, seed=1)


def apple():
    m = bumpy([0.037, 0.037, 0.034], 0.04, seed=2)
    v = m.vertices
    r = np.linalg.norm(v[:, :2], axis=1)
    v[:, 2] -= 0.006 * np.exp(-((r / 0.01) ** 2)) * np.sign(v[:, 2])  # dimples at stem and base
    m.vertices = v
    return m


def lemon():
    m = bumpy([0.037, 0.026, 0.026], 0.015, seed=3)
    v = m.vertices
    v[:, 0] *= 1.0 + 0.25 * (np.abs(v[:, 0]) / 0.037) ** 6  # pointed ends
    m.vertices = v
    return m


def banana():
    c = _arc(0.19, 0.03)
    s = np.linspace(0, 1, len(c))
    return tube(c, 0.017 * np.sin(np.pi * (0.08 + 0.84 * s)) ** 0.5)


def carrot():
    c = np.stack([np.linspace(0, 0.17, 20), np.zeros(20), np.zeros(20)], axis=1)
    return tube(c, np.linspace(0.016, 0.003, 20))


def potato():
    return bumpy([0.045, 0.031, 0.025], 0.08, seed=4)


# --- household_utensil_tool --------------------------------------------------------------------


def hammer():
    handle = tube(
        np.stack([np.linspace(-0.14, 0.12, 8), np.zeros(8), np.zeros(8)], axis=1), np.full(8, 0.013)
    )
    head = trimesh.creation.box([0.03, 0.11, 0.03])
    head.apply_translation([0.13, 0.01, 0.0])
    return _union(handle, head)


def screwdriver():
    x = np.linspace(0, 0.1, 8)
    grip = tube(np.stack([x, np.zeros(8), np.zeros(8)], axis=1), 0.015 - 0.002 * (x / 0.1) ** 2)
    x2 = np.linspace(0.095, 0.2, 6)
    shaft = tube(np.stack([x2, np.zeros(6), np.zeros(6)], axis=1), np.full(6, 0.003))
    return _union(grip, shaft)


def spatula():
    handle = trimesh.creation.box([0.16, 0.022, 0.012])
    blade = trimesh.creation.box([0.09, 0.07, 0.003])
    blade.apply_translation([0.12, 0, -0.0045])
    return _union(handle, blade)


def plate():
    outer = _cyl(0.12, 0.018, sections=64)
    well = _cyl(0.085, 0.02, z0=0.005, sections=64)
    return _tm(_m3(outer) - _m3(well))


def mug():
    body = _m3(_cyl(0.041, 0.096)) - _m3(_cyl(0.036, 0.1, z0=0.007))
    t = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 16)
    handle = tube(
        np.stack([0.041 + 0.028 * np.cos(t), np.zeros(16), 0.05 + 0.03 * np.sin(t)], axis=1),
        np.full(16, 0.006),
    )
    return _tm(body + _m3(handle))


# --- packed_goods_drink_bread ------------------------------------------------------------------


def cereal_box():
    return _box(0.19, 0.07, 0.27)


def soda_can():
    return _union(_cyl(0.033, 0.112, z0=0.005), _cyl(0.027, 0.122))


def bottle():
    body = _cyl(0.034, 0.15)
    z = np.linspace(0.145, 0.2, 8)
    shoulder = tube(np.stack([np.zeros(8), np.zeros(8), z], axis=1), np.linspace(0.034, 0.013, 8) ** 1.0)
    cap = _cyl(0.015, 0.02, z0=0.195)
    return _union(body, shoulder, cap)


def loaf():
    import manifold3d as m3

    pts = [[sx * 0.11, sy * 0.045, z] for sx in (-1, 1) for sy in (-1, 1) for z in (0.0, 0.055)]
    balls = [m3.Manifold.sphere(0.02, 24).translate(np.add(p, [0, 0, 0.02])) for p in pts]
    return _tm(m3.Manifold.batch_hull(balls))


def milk_carton():
    box = _box(0.07, 0.07, 0.19)
    roof = trimesh.convex.convex_hull(
        np.array(
            [[x, y, 0.19] for x in (-0.035, 0.035) for y in (-0.035, 0.035)]
            + [[x, 0, 0.215] for x in (-0.035, 0.035)]
        )
    )
    return _union(box, roof)


def jar():
    return _union(_cyl(0.04, 0.09), _cyl(0.042, 0.02, z0=0.085))


# name: (generator, category, mass in kg, label)
OBJECTS: dict[str, tuple[Callable[[], trimesh.Trimesh], str, float, str]] = {
    "orange": (orange, "fruit_vegetable", 0.14, "orange, 7.6 cm"),
    "apple": (apple, "fruit_vegetable", 0.15, "apple, 7.4 cm"),
    "lemon": (lemon, "fruit_vegetable", 0.10, "lemon, 9 cm, pointed ends"),
    "banana": (banana, "fruit_vegetable", 0.12, "banana, 19 cm, curved"),
    "carrot": (carrot, "fruit_vegetable", 0.07, "carrot, 17 cm, tapered"),
    "potato": (potato, "fruit_vegetable", 0.20, "potato, 9 cm, bumpy"),
    "hammer": (hammer, "household_utensil_tool", 0.50, "hammer, rod with a head"),
    "screwdriver": (screwdriver, "household_utensil_tool", 0.09, "screwdriver, handle and thin shaft"),
    "spatula": (spatula, "household_utensil_tool", 0.07, "spatula, handle and thin flat blade"),
    "plate": (plate, "household_utensil_tool", 0.40, "plate, 24 cm, thin and flat"),
    "mug": (mug, "household_utensil_tool", 0.33, "mug with a handle"),
    "cereal_box": (cereal_box, "packed_goods_drink_bread", 0.50, "cereal box, 27 cm"),
    "soda_can": (soda_can, "packed_goods_drink_bread", 0.37, "330 ml can"),
    "bottle": (bottle, "packed_goods_drink_bread", 0.55, "500 ml bottle"),
    "loaf": (loaf, "packed_goods_drink_bread", 0.45, "loaf of bread"),
    "milk_carton": (milk_carton, "packed_goods_drink_bread", 1.05, "1 l milk carton"),
    "jar": (jar, "packed_goods_drink_bread", 0.40, "jar with a lid"),
}


def generate(name: str) -> trimesh.Trimesh:
    """One builtin object's mesh, resting on z = 0."""
    m = OBJECTS[name][0]()
    m.apply_translation([0.0, 0.0, -m.bounds[0][2]])
    return m


def write_builtin_meshes(folder: str | Path) -> list[ObjectSource]:
    """Generate the builtin meshes and manifest into `folder` (reused while unchanged)."""
    folder = Path(folder)
    stamp = folder / ".generator"
    want = json.dumps({"version": GENERATOR_VERSION, "objects": sorted(OBJECTS)})
    if not (stamp.exists() and stamp.read_text() == want):
        folder.mkdir(parents=True, exist_ok=True)
        entries = []
        for name, (_, category, mass, label) in OBJECTS.items():
            generate(name).export(folder / f"{name}.obj")
            entries.append({"name": label, "file": f"{name}.obj", "category": category, "mass_kg": mass})
        write_json_atomic(
            folder / "manifest.json", {"source": "grit builtin procedural set", "objects": entries}
        )
        stamp.write_text(want)
    sources, _ = scan_folder(folder)
    return sources
