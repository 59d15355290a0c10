"""`grit bench plan-depth`: how well `grit plan` measures objects from one RGB-D view.

Each mesh of a folder (a YCB-style manifest.json names them, with categories) is rendered standing on
a table by MuJoCo (320x240, fovy 55 deg, a camera 0.62 m from the table centre looking down about
40 deg; exact depth, no sensor noise: this measures the pipeline, not a camera), planned offline from
the RGB image, its depth and the camera, and compared with what the planner measures on the full mesh:
object height, wrap width (the narrower horizontal side), the object's position in the table plane,
the inferred category against the manifest's, and the grasp type against the mesh's choice.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from grit_cli import console
from grit_cli.errors import GritError

WIDTH, HEIGHT, FOVY = 320, 240, 55.0
CAMERA_POS = (-0.45, -0.15, 0.4)
CATEGORIES_KNOWN = ("fruit_vegetable", "household_utensil_tool", "packed_goods_drink_bread")


def render_on_table(mesh_file: Path, folder: Path, pos: tuple[float, float] = (0.03, -0.02),
                    name: str = "scene") -> dict:  # fmt: skip
    """RGB (png) and depth (npy, meters) of a mesh standing on a table at `pos`, with the camera's
    intrinsics and world_to_camera in a JSON file beside them (the names `grit plan` looks for)."""
    import mujoco
    import trimesh
    from PIL import Image

    zmin = trimesh.load(mesh_file, force="mesh").bounds[0, 2]
    xml = f"""<mujoco><asset><mesh name="m" file="{Path(mesh_file).resolve()}"/></asset>
      <visual><global offwidth="{WIDTH}" offheight="{HEIGHT}"/></visual><worldbody><light pos="0 0 1.5"/>
      <geom type="plane" size="1 1 0.01" rgba=".6 .6 .55 1"/>
      <geom type="mesh" mesh="m" pos="{pos[0]} {pos[1]} {-zmin}" rgba=".8 .2 .15 1"/>
      <camera name="c" mode="targetbody" target="world" pos="{" ".join(map(str, CAMERA_POS))}" fovy="{FOVY}"/>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    r = mujoco.Renderer(model, HEIGHT, WIDTH)
    try:
        r.update_scene(data, "c")
        rgb = r.render()
        r.enable_depth_rendering()
        r.update_scene(data, "c")
        depth = r.render()
    finally:
        r.close()
    f = 0.5 * HEIGHT / np.tan(np.radians(FOVY) / 2)
    R_wc = data.cam_xmat[0].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # MuJoCo camera -> OpenCV axes
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_wc.T, -R_wc.T @ data.cam_xpos[0]
    folder.mkdir(parents=True, exist_ok=True)
    img, dep, cam = folder / f"{name}.png", folder / f"{name}.depth.npy", folder / f"{name}.camera.json"
    Image.fromarray(rgb).save(img)
    np.save(dep, depth.astype(np.float32))
    intr = {"fx": f, "fy": f, "cx": (WIDTH - 1) / 2, "cy": (HEIGHT - 1) / 2}
    cam.write_text(json.dumps({**intr, "world_to_camera": T.tolist()}))
    return {"image": img, "depth": depth, "intrinsics": intr, "camera": cam, "pos": pos}


@dataclasses.dataclass(frozen=True)
class PlanDepthRow:
    name: str
    category: str
    category_depth: str
    height_err_m: float
    wrap_err_m: float
    position_err_m: float
    taxonomy_mesh: int
    taxonomy_depth: int
    seconds: float


def run_plan_depth_bench(mesh_dir: Path, only: tuple[str, ...] = ()) -> list[PlanDepthRow]:
    from grit_cli.plan import PlanOptions, load_plans, run_plan
    from grit_cli.plan.geometry import from_mesh

    manifest = Path(mesh_dir) / "manifest.json"
    if not manifest.is_file():
        raise GritError(
            f"{mesh_dir} has no manifest.json naming its meshes: give a folder like ../shared/data/ycb"
        )
    entries = [o for o in json.loads(manifest.read_text())["objects"] if not only or o["name"] in only]
    if not entries:
        raise GritError(f"none of {', '.join(only)} is in {manifest}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="grit-bench-plan-") as tmp:
        tmp = Path(tmp)
        for o in entries:
            mesh = Path(mesh_dir) / o["file"]
            truth = from_mesh(mesh)
            by_mesh = load_plans(
                run_plan(PlanOptions(mesh=mesh, out=tmp / o["name"] / "mesh", backend="offline")).out
            )
            s = render_on_table(Path(mesh_dir) / o["file"], tmp / o["name"], name=o["name"])
            t0 = time.perf_counter()
            res = run_plan(PlanOptions(images=(s["image"],), out=tmp / o["name"] / "out", backend="offline"))
            seconds = time.perf_counter() - t0
            plan = load_plans(res.out)[o["name"]]
            xy = np.asarray(plan["object_position"][:2]) - (np.asarray(s["pos"]) + truth.center[:2])
            rows.append(PlanDepthRow(
                name=o["name"], category=o.get("category", ""), category_depth=plan["category"] or "",
                height_err_m=abs(plan["object"]["height_m"] - truth.height),
                wrap_err_m=abs(plan["object"]["wrap_width_m"] - truth.wrap_width),
                position_err_m=float(np.linalg.norm(xy)),
                taxonomy_mesh=int(next(iter(by_mesh.values()))["taxonomy"]["id"]),
                taxonomy_depth=int(plan["taxonomy"]["id"]), seconds=seconds,
            ))  # fmt: skip
            r = rows[-1]
            console.log(f"  {o['name']}: height {100 * r.height_err_m:.2f} cm, "
                        f"wrap {100 * r.wrap_err_m:.2f} cm, "
                        f"position {100 * r.position_err_m:.2f} cm")  # fmt: skip
    return rows


def summary(rows: list[PlanDepthRow]) -> dict:
    """The figures BENCHMARKS.md reports: medians and maxima, agreement counts, planning time."""
    col = lambda k: np.array([getattr(r, k) for r in rows])  # noqa: E731
    known = [r for r in rows if r.category in CATEGORIES_KNOWN]
    out = {"objects": len(rows)}
    for k in ("height_err_m", "wrap_err_m", "position_err_m"):
        worst = rows[int(np.argmax(col(k)))].name
        out[k] = {"median": float(np.median(col(k))), "max": float(col(k).max()), "worst": worst}
    out["category_agree"] = [sum(r.category_depth == r.category for r in known), len(known)]
    out["taxonomy_agree"] = [sum(r.taxonomy_depth == r.taxonomy_mesh for r in rows), len(rows)]
    out["seconds_median"] = float(np.median(col("seconds")))
    return out


def format_summary(s: dict) -> str:
    cm = lambda k: f"median {100 * s[k]['median']:.2f} cm, max {100 * s[k]['max']:.2f} cm ({s[k]['worst']})"  # noqa: E731
    return "\n".join([
        f"{s['objects']} objects, one RGB-D view each:",
        f"  object height error   {cm('height_err_m')}",
        f"  wrap width error      {cm('wrap_err_m')}",
        f"  position error (xy)   {cm('position_err_m')}",
        f"  category as labelled  {s['category_agree'][0]}/{s['category_agree'][1]}",
        f"  grasp type as mesh's  {s['taxonomy_agree'][0]}/{s['taxonomy_agree'][1]}",
        f"  planning              {s['seconds_median']:.2f} s per image (median, grit plan end to end)",
    ])  # fmt: skip
