"""`grit assets`: build an object set in parallel, cached per object, reporting per-object failures.

Each object's asset is cached under `objects/<set>/cache/objects/<key>.h5`, where the key hashes
the mesh file's content and every option that changes the asset, so a second run, or a run that
adds objects, only builds what changed. A broken mesh is reported with its reason and skipped;
the rest of the set still builds. A worker that crashes in native code (CoACD, the decimator) is
retried alone, so that the crash is pinned on the object that caused it.
"""

from __future__ import annotations

import concurrent.futures as cf
import ctypes
import dataclasses
import multiprocessing
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from grit_cli import console, paths
from grit_cli.artifacts import (
    ASSETS,
    MANIFEST_NAME,
    atomic_path,
    clean_stale_tmp,
    sha256_json,
    up_to_date,
    write_manifest,
)
from grit_cli.assets.options import AssetsOptions, ObjectOptions
from grit_cli.assets.sources import Missing, ObjectSource
from grit_cli.config import to_dict
from grit_cli.errors import GritError, WorkFailed

# Bump when the per-object pipeline changes what it produces, to invalidate every cache entry.
PIPELINE_VERSION = 5


def object_options(opts: AssetsOptions) -> ObjectOptions:
    """The per-object part of the options."""
    return ObjectOptions(**{f.name: getattr(opts, f.name) for f in dataclasses.fields(ObjectOptions)})


def cache_key(src: ObjectSource, obj: ObjectOptions) -> str:
    """Content-and-parameter hash of one object's asset."""
    return sha256_json(
        {
            "pipeline": PIPELINE_VERSION,
            "source_hash": src.source_hash,
            "category": src.category,
            "label": src.label,
            "mass": src.mass,
            "units": src.units,
            "options": to_dict(obj),
        }
    )[:32]


MAX_GRASPABLE_M = 1.0
"""Largest extent an object set's object may have without a warning (m)."""

# ----------------------------------------------------------------------------- workers


def _init_worker(threads: int, parent: int) -> None:
    os.environ["OMP_NUM_THREADS"] = str(threads)  # CoACD's OpenMP: share the cores among workers
    _die_with(parent)


def _die_with(parent: int) -> None:
    """End this worker when `parent` dies, even by SIGKILL (which runs no cleanup of the pool)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:  # it died before the line above
        os._exit(1)

    def watch() -> None:  # where prctl is missing (not Linux): poll for the parent's death
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _build_one(src: ObjectSource, obj: ObjectOptions, cache_file: str) -> dict:
    """Worker: build one object into its cache file; returns its status (never raises)."""
    import h5py

    from grit_cli.assets.mesh import ObjectError
    from grit_cli.assets.objectset import write_asset
    from grit_cli.assets.prepare import prepare_object

    t = time.perf_counter()
    try:
        asset = prepare_object(src, obj)
    except ObjectError as e:
        return {"name": src.name, "ok": False, "reason": e.reason, "seconds": time.perf_counter() - t}
    except Exception as e:  # a bug or a library failure on this input: report it, build the rest
        reason = f"{e.__class__.__name__}: {str(e).splitlines()[0] if str(e) else ''}".rstrip(": ")
        return {"name": src.name, "ok": False, "reason": reason, "seconds": time.perf_counter() - t}
    with atomic_path(cache_file) as tmp, h5py.File(tmp, "w") as f:
        write_asset(f.create_group(src.name), asset)
    return {"name": src.name, "ok": True, "reason": "", "seconds": time.perf_counter() - t}


def _pool(jobs: int) -> cf.ProcessPoolExecutor:
    threads = max(1, (os.cpu_count() or 1) // jobs)
    ctx = multiprocessing.get_context("spawn")  # no fork after warp, OpenMP or h5py initialized
    return cf.ProcessPoolExecutor(
        max_workers=jobs, mp_context=ctx, initializer=_init_worker, initargs=(threads, os.getpid())
    )


def build_objects(
    todo: list[tuple[ObjectSource, Path]], obj: ObjectOptions, jobs: int, advance
) -> dict[str, dict]:
    """Build every (source, cache file) pair in `jobs` processes; status per object name."""
    results: dict[str, dict] = {}
    pending = list(todo)
    solo = False  # after a crash, one object per pool so that a crash names its object
    while pending:
        batch, pending = (pending[:1], pending[1:]) if solo else (pending, [])
        retry: list[tuple[ObjectSource, Path]] = []
        with _pool(1 if solo else jobs) as pool:
            futures = {pool.submit(_build_one, s, obj, str(c)): (s, c) for s, c in batch}
            for fut in cf.as_completed(futures):
                s, c = futures[fut]
                try:
                    r = fut.result()
                except cf.process.BrokenProcessPool:
                    if solo:
                        r = {
                            "name": s.name,
                            "ok": False,
                            "seconds": 0.0,
                            "reason": "the worker process crashed in native code while building it",
                        }
                    else:
                        retry.append((s, c))
                        continue
                results[s.name] = r
                advance(1, f"{s.name} {'ok' if r['ok'] else 'FAILED'}")
        if retry:
            solo = True
            pending = retry + pending
    return results


# ----------------------------------------------------------------------------- the set


def assign_splits(names: list[str], categories: list[str], fixed: list[str | None], frac: float, seed: int):
    """Per-category held-out test split, deterministic in (name, seed); manifest splits win."""
    split = {n: (f or "train") for n, f in zip(names, fixed, strict=True)}
    if frac <= 0:
        return split
    for cat in sorted(set(categories)):
        free = [n for n, c, f in zip(names, categories, fixed, strict=True) if c == cat and not f]
        free.sort(key=lambda n: sha256_json([n, seed]))
        for n in free[: int(round(frac * len(free)))]:
            split[n] = "test"
    return split


def resolve_sources(opts: AssetsOptions, set_dir: Path) -> tuple[list[ObjectSource], list[Missing]]:
    """The objects to build and the manifest entries whose mesh is missing."""
    from grit_cli.assets.sources import scan_folder

    if opts.source == "builtin":
        from grit_cli.assets.builtin import write_builtin_meshes

        return write_builtin_meshes(set_dir / "cache" / "builtin"), []
    if opts.source == "dir":
        if opts.from_dir is None:
            raise GritError("--source dir needs --from DIR (a folder of meshes)")
        return scan_folder(opts.from_dir)
    from grit_cli.assets import download

    if opts.source == "ycb":
        return scan_folder(
            download.fetch_ycb(opts.download_dir, opts.base_url or download.YCB_BASE_URL, opts.only)
        )
    if opts.subset != "robocasa":
        raise GritError(f"unknown Objaverse subset '{opts.subset}': only robocasa is defined")
    if opts.registry is None:
        raise GritError("--source objaverse needs --registry FILE, the RoboCasa uid/category list")
    folder = download.fetch_objaverse(
        opts.registry, opts.download_dir, opts.base_url or download.OBJAVERSE_BASE_URL
    )
    return scan_folder(folder)


def run_assets(opts: AssetsOptions) -> dict:
    """Build (or reuse) the object set; returns the summary that `grit assets` prints."""
    t0 = time.perf_counter()
    paths.check_folder(opts.out_dir, "--out")
    root = Path(opts.out_dir) if opts.out_dir else paths.objects_dir()
    default = {"builtin": "builtin", "ycb": "ycb", "objaverse": "robocasa"}.get(opts.source)
    if opts.source == "dir" and opts.from_dir is not None:
        default = Path(opts.from_dir).resolve().name
    name = paths.check_name(opts.name or default or "objects", "object set")
    set_dir = root / name
    created = not set_dir.exists()
    try:
        return _build_set(opts, name, set_dir, t0)
    except BaseException:
        # a failed first build leaves no empty objects/<name>/ behind (built objects' cache stays)
        if created and set_dir.is_dir() and not any(p.is_file() for p in set_dir.rglob("*")):
            shutil.rmtree(set_dir, ignore_errors=True)
        raise


def _build_set(opts: AssetsOptions, name: str, set_dir: Path, t0: float) -> dict:
    set_dir.mkdir(parents=True, exist_ok=True)
    clean_stale_tmp(set_dir)
    sources, missing = resolve_sources(opts, set_dir)
    if opts.only:
        unknown = sorted(set(opts.only) - {s.name for s in sources} - {m.name for m in missing})
        if unknown:
            raise GritError(f"--only names objects not in the source: {', '.join(unknown)}")
        sources = [s for s in sources if s.name in opts.only]
        missing = [m for m in missing if m.name in opts.only]
    obj = object_options(opts)
    keys = {s.name: cache_key(s, obj) for s in sources}
    config = {k: v for k, v in to_dict(opts).items() if k not in ("jobs", "force", "out_dir", "download_dir")}
    inputs = {f"object:{n}": k for n, k in sorted(keys.items())}
    if not opts.force and up_to_date(set_dir, ASSETS, config, inputs):
        return _summary_from_manifest(set_dir, time.perf_counter() - t0)

    cache_dir = set_dir / "cache" / "objects"
    cache_dir.mkdir(parents=True, exist_ok=True)
    clean_stale_tmp(cache_dir)
    files = {s.name: cache_dir / f"{keys[s.name]}.h5" for s in sources}
    todo = [(s, files[s.name]) for s in sources if opts.force or not files[s.name].exists()]
    jobs = opts.jobs if opts.jobs > 0 else (os.cpu_count() or 1)
    jobs = max(1, min(jobs, len(todo))) if todo else 1
    results: dict[str, dict] = {}
    if todo:
        _warm_kernels()
        console.log(f"building {len(todo)} of {len(sources)} objects with {jobs} worker(s) into {set_dir}")
        with console.progress("objects", len(todo)) as advance:
            results = build_objects(todo, obj, jobs, advance)
    for s in sources:
        results.setdefault(s.name, {"name": s.name, "ok": True, "reason": "", "seconds": 0.0, "cached": True})
    failures = [{"name": m.name, "reason": m.reason} for m in missing]
    failures += [{"name": n, "reason": r["reason"]} for n, r in sorted(results.items()) if not r["ok"]]
    built = [s for s in sources if results[s.name]["ok"]]
    if not built:
        detail = "; ".join(f"{f['name']}: {f['reason']}" for f in failures[:3])
        raise WorkFailed(f"no object of {set_dir} could be built ({detail})")
    from grit_cli.assets.writer import write_set

    split = assign_splits(
        [s.name for s in built],
        [s.category for s in built],
        [s.split for s in built],
        opts.test_fraction,
        opts.split_seed,
    )
    rows = write_set(set_dir, name, built, files, split, obj, results)
    for row in rows:  # a hand grasps 1.5-30 cm; beyond a metre the units are almost surely wrong
        big = max(row["extents_m"])
        if big > MAX_GRASPABLE_M:
            console.warn(f"{row['name']} is {big:.2f} m across: no hand grasps that; check its units "
                         "(its manifest entry's \"units\": m, cm or mm)")  # fmt: skip
    write_manifest(set_dir, ASSETS, config, inputs, extra={"objects": rows, "failures": failures})
    return {
        "set": name,
        "folder": str(set_dir),
        "objects": len(built),
        "built": sum(1 for s in built if not results[s.name].get("cached")),
        "cached": sum(1 for s in built if results[s.name].get("cached")),
        "failed": len(failures),
        "failures": failures,
        "rows": rows,
        "skipped": False,
        "seconds": round(time.perf_counter() - t0, 2),
    }


def _warm_kernels() -> None:
    """Compile the Warp kernels once here, so that workers never race to compile them."""
    from grit_cli.assets.meshquery import MeshQuery

    MeshQuery(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float), np.array([[0, 1, 2]])).query(
        np.zeros((1, 3))
    )


def _summary_from_manifest(set_dir: Path, seconds: float) -> dict:
    import json

    data = json.loads((set_dir / MANIFEST_NAME).read_text())
    rows, failures = data["extra"]["objects"], data["extra"]["failures"]
    return {
        "set": set_dir.name,
        "folder": str(set_dir),
        "objects": len(rows),
        "built": 0,
        "cached": len(rows),
        "failed": len(failures),
        "failures": failures,
        "rows": rows,
        "skipped": True,
        "seconds": round(seconds, 2),
    }
