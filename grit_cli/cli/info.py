"""`grit info`: package and dependency versions, the warp devices seen, where artifacts live."""

from __future__ import annotations

import importlib.metadata as md
import platform
from pathlib import Path

import typer

from grit_cli import __version__, console, paths
from grit_cli.cli.common import Shared, shared_options

DEPENDENCIES = (
    "mujoco",
    "mujoco-warp",
    "warp-lang",
    "torch",
    "rsl-rl-lib",
    "tensordict",
    "trimesh",
    "coacd",
    "h5py",
    "typer",
    "rich",
    "numpy",
    "mujoco-menagerie",
    "onnxruntime",
)


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in DEPENDENCIES:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = None
    return out


def warp_devices() -> list[str]:
    """Devices warp sees (cpu, cuda:N)."""
    try:
        from grit_cli.sim import warp_runtime

        return [str(d) for d in warp_runtime.init().get_devices()]
    except Exception as e:  # warp missing or broken: report it, don't fail
        return [f"unavailable ({e.__class__.__name__}: {e})"]


def _folder(folder: Path) -> dict[str, object]:
    files = [p for p in folder.rglob("*") if p.is_file()] if folder.is_dir() else []
    return {"folder": str(folder), "bytes": sum(p.stat().st_size for p in files), "files": len(files)}


def warp_kernel_cache() -> dict[str, object]:
    """Where warp keeps its compiled kernels (WARP_CACHE_PATH or GRIT_CACHE moves it) and how much it
    holds: ship this folder with a cluster job (`grit train-teacher ... --warmup-only` fills it), and its
    first step skips the kernel compile."""
    try:
        from grit_cli.sim import warp_runtime

        folder = Path(warp_runtime.init().config.kernel_cache_dir or "")
    except Exception as e:
        return {"folder": f"unavailable ({e.__class__.__name__})", "bytes": 0, "files": 0}
    return {**_folder(folder), "env": "WARP_CACHE_PATH", "compile_threads": warp_runtime.compile_threads()}


def scene_cache() -> dict[str, object]:
    """grit's compiled scenes (one .npz per hand, object set and physics settings; GRIT_CACHE moves it)."""
    return {**_folder(paths.cache_dir() / "scenes"), "env": "GRIT_CACHE"}


def torch_devices() -> list[str]:
    try:
        import torch

        devs = ["cpu"]
        if torch.cuda.is_available():
            devs += [f"cuda:{i} ({torch.cuda.get_device_name(i)})" for i in range(torch.cuda.device_count())]
        return devs
    except Exception as e:
        return [f"unavailable ({e.__class__.__name__})"]


def register(app: typer.Typer) -> None:
    @app.command("info")
    @shared_options("quiet", "json", "debug")
    def info(shared: Shared = Shared()) -> None:
        """Print grit's version, its dependencies' versions, the devices seen and artifact locations."""
        summary = {
            "grit": __version__,
            "python": platform.python_version(),
            "platform": platform.platform(),
            "dependencies": versions(),
            "warp_devices": warp_devices(),
            "warp_kernel_cache": warp_kernel_cache(),
            "scene_cache": scene_cache(),
            "torch_devices": torch_devices(),
            "artifacts": {
                "objects": str(paths.objects_dir().resolve()),
                "taxonomies": str(paths.taxonomies_dir().resolve()),
                "runs": str(paths.runs_dir().resolve()),
            },
        }
        lines = [f"grit {__version__} (python {summary['python']}, {summary['platform']})", "dependencies:"]
        lines += [f"  {k:<18} {v or 'not installed'}" for k, v in summary["dependencies"].items()]
        lines.append("warp devices:  " + ", ".join(summary["warp_devices"]))
        lines.append("torch devices: " + ", ".join(summary["torch_devices"]))
        kc = summary["warp_kernel_cache"]
        lines.append(f"warp kernels:  {kc['folder']} ({kc['bytes'] / 1e6:.1f} MB in {kc['files']} files; "
                     "WARP_CACHE_PATH or GRIT_CACHE moves it)")  # fmt: skip
        if "compile_threads" in kc:
            lines.append(f"warp compile:  {kc['compile_threads']} threads "
                         "(GRIT_WARP_COMPILE_THREADS; 1: each module at its first launch)")  # fmt: skip
        sc = summary["scene_cache"]
        lines.append(f"scenes:        {sc['folder']} ({sc['bytes'] / 1e6:.1f} MB in {sc['files']} files; "
                     "GRIT_CACHE moves it)")  # fmt: skip
        lines.append("artifacts:")
        lines += [f"  {k:<11} {v}" for k, v in summary["artifacts"].items()]
        console.result(summary, "\n".join(lines))
