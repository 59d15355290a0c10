"""`grit assets`: build a simulation-ready object set (CoACD hulls, point clouds, grids, MJCF)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from grit_cli import console
from grit_cli.assets.options import AssetsOptions, ObjectOptions
from grit_cli.cli.common import Shared, shared_options
from grit_cli.config import field_help

SOURCES = ("builtin", "dir", "ycb", "objaverse")


_H = {**field_help(ObjectOptions), **field_help(AssetsOptions)}


def _set_keys() -> str:
    """The per-object --set keys with their defaults, for the help's epilog."""
    from grit_cli.config import to_dict

    def flat(d: dict, prefix: str = "") -> list[str]:
        out = []
        for k, v in d.items():
            out += flat(v, f"{prefix}{k}.") if isinstance(v, dict) else [f"{prefix}{k}={v}"]
        return out

    return "Per-object --set keys (defaults): " + ", ".join(flat(to_dict(ObjectOptions())))


def format_table(summary: dict) -> str:
    """The per-object summary table and the failures, as text."""
    rows = summary["rows"]
    head = (
        f"{'object':<26} {'category':<26} {'hulls':>5} {'vol':>6} {'err mm':>7} {'max mm':>7} "
        f"{'kg':>6} {'rest':>5}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        rest = {True: "yes", False: "NO", None: "-"}[r["settled"]]
        lines.append(
            f"{r['name'][:26]:<26} {r['category'][:26]:<26} {r['hulls']:>5} {r['volume_ratio']:>6.2f} "
            f"{r['surface_error_mean_mm']:>7.2f} {r['surface_error_max_mm']:>7.1f} {r['mass_kg']:>6.3f} "
            f"{rest:>5}"
        )
    for f in summary["failures"]:
        lines.append(f"{f['name'][:26]:<26} FAILED: {f['reason']}")
    state = "up to date" if summary["skipped"] else f"built {summary['built']}, cached {summary['cached']}"
    lines.append(
        f"{summary['set']}: {summary['objects']} objects in {summary['folder']} ({state}, "
        f"{summary['failed']} failed, {summary['seconds']:.1f} s)"
    )
    return "\n".join(lines)


def register(app: typer.Typer) -> None:
    @app.command("assets", epilog=_set_keys())
    @shared_options()
    def assets(
        source: Annotated[
            str | None, typer.Option("--source", help=_H["source"] + f" ({', '.join(SOURCES)})")
        ] = None,
        from_dir: Annotated[Path | None, typer.Option("--from", help=_H["from_dir"], metavar="DIR")] = None,
        subset: Annotated[str | None, typer.Option("--subset", help=_H["subset"])] = None,
        registry: Annotated[
            Path | None, typer.Option("--registry", help=_H["registry"], metavar="FILE")
        ] = None,
        name: Annotated[str | None, typer.Option("--name", help=_H["name"])] = None,
        out: Annotated[Path | None, typer.Option("--out", help=_H["out_dir"], metavar="DIR")] = None,
        jobs: Annotated[int | None, typer.Option("--jobs", "-j", help=_H["jobs"])] = None,
        only: Annotated[list[str] | None, typer.Option("--only", help=_H["only"], metavar="NAME")] = None,
        test_fraction: Annotated[
            float | None, typer.Option("--test-fraction", help=_H["test_fraction"])
        ] = None,
        download_dir: Annotated[Path | None, typer.Option("--download-dir", help=_H["download_dir"])] = None,
        base_url: Annotated[str | None, typer.Option("--base-url", help=_H["base_url"])] = None,
        shared: Shared = Shared(),
    ) -> None:
        """Build objects/<set>/: objects.h5 (hulls, surface points, grids, mass, inertia), meshes/, manifest.

        Sources: the builtin procedural set (default, offline);
        --from DIR: obj, stl, ply, glb files or YCB-style folders, with an optional manifest.json;
        --source ycb: the paper's 30 YCB objects, downloaded;
        --source objaverse --subset robocasa --registry FILE: RoboCasa's Objaverse objects.

        Objects build in parallel and are cached by content and parameters.
        A broken mesh is reported with its reason and skipped; the rest of the set still builds.
        Per-object options go through --set, e.g. --set coacd.threshold=0.1 --set grid.resolution=64.
        """
        from grit_cli.assets.build import run_assets
        from grit_cli.errors import GritError

        opts = shared.resolve(AssetsOptions)
        if source is not None and source not in SOURCES:
            raise GritError(f"unknown --source '{source}': use one of {', '.join(SOURCES)}")
        given = {
            "source": source or ("dir" if from_dir is not None else None),
            "from_dir": from_dir,
            "subset": subset,
            "registry": registry,
            "name": name,
            "out_dir": out,
            "jobs": jobs,
            "test_fraction": test_fraction,
            "download_dir": download_dir,
            "base_url": base_url,
        }
        opts = dataclasses.replace(
            opts,
            **{k: v for k, v in given.items() if v is not None},
            only=tuple(only) if only else opts.only,
            force=shared.force or opts.force,
        )
        if not 0.0 <= opts.test_fraction < 1.0:
            raise GritError(f"--test-fraction must be in [0, 1), not {opts.test_fraction}")
        summary = run_assets(opts)
        console.result(summary, format_table(summary))
