"""The grid look-up of the teacher's features, torch against the warp kernel, at the env's sizes.

    python -m grit_cli.bench.grid --objects ycb --device cuda --num-envs 8192,32768

Each row: milliseconds per query (the env runs two per step) for W worlds x P points (the hand's pads and
the 128 basis points), random objects and points around them, and the largest difference between the two.
"""

from __future__ import annotations

import argparse
import time

import torch

from grit_cli.hands import DEFAULT_HAND
from grit_cli.task.geometry import GridSet
from grit_cli.timing import sync


def _time(fn, reps: int, device: torch.device) -> float:
    fn()
    sync(device)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    sync(device)
    return (time.perf_counter() - t0) / reps * 1e3


def run(objects: str, device: str, counts: list[int], points: int, reps: int) -> list[dict]:
    from grit_cli.task.inputs import load_inputs

    objs = load_inputs(DEFAULT_HAND, objects).objects
    dev = torch.device(device)
    grids = {k: GridSet.of([o.grid for o in objs], dev, kernel=k) for k in ("torch", "warp")}
    g = torch.Generator(device=dev).manual_seed(0)
    rows = []
    for W in counts:
        obj = torch.randint(0, len(objs), (W,), device=dev, generator=g)
        p = (torch.rand(W, points, 3, device=dev, generator=g) - 0.5) * 0.3
        ms = {k: _time(lambda k=k, obj=obj, p=p: grids[k].query(obj, p), reps, dev) for k in grids}
        (d0, c0), (d1, c1) = (grids[k].query(obj, p) for k in ("torch", "warp"))
        diff = max(float((d0 - d1).abs().max()), float((c0 - c1).abs().max()))
        rows.append(dict(num_envs=W, points=points, device=str(dev), torch_ms=ms["torch"], warp_ms=ms["warp"],
                         speedup=ms["torch"] / ms["warp"], max_abs_diff=diff))  # fmt: skip
        print(f"{W} worlds x {points} points on {dev}: torch {ms['torch']:.3f} ms, warp {ms['warp']:.3f} ms "
              f"({ms['torch'] / ms['warp']:.1f}x), max difference {diff:.1e}", flush=True)  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="ycb")
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--num-envs", default="8192,32768")
    ap.add_argument("--points", type=int, default=150)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    rows = run(a.objects, a.device, [int(x) for x in a.num_envs.split(",")], a.points, a.reps)
    if a.out:
        from grit_cli.artifacts import write_json_atomic

        write_json_atomic(a.out, rows)


if __name__ == "__main__":
    main()
