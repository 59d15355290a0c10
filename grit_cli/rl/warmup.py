"""`grit train-teacher ... --warmup-only`: compile and cache what a training job needs, then exit.

A cold start spends its time in compiles that are cached on disk: the physics scene of the object set
(grit's scene cache) and MuJoCo Warp's kernels (warp's kernel cache), among them the ray casts of the
student's depth camera, which distillation and `grit eval --policy student` launch. Warming up builds
the job's environment with the job's own options and config, takes env steps through a reset and casts
rays, so a cluster job that ships paths.cache_dir() (GRIT_CACHE) starts without compiling. The
CUDA graph is captured per process and is not among them (about a second on a card).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch

from grit_cli import console, paths
from grit_cli.errors import WorkFailed
from grit_cli.timing import sync


def _size(folder: Path | None) -> tuple[int, int]:
    if folder is None or not folder.is_dir():
        return 0, 0
    files = [p for p in folder.rglob("*") if p.is_file()]
    return sum(p.stat().st_size for p in files), len(files)


def warm_up(plan, cuda_arch: int | None = None) -> dict[str, Any]:
    """Build `plan`'s environment (rl.teacher.Plan), step it through a reset and cast rays; with `cuda_arch`,
    compile the kernels it loaded for that card too; report the time and what the caches hold."""
    from grit_cli.sim import warp_runtime
    from grit_cli.sim.scene_cache import cache_file, scene_key
    from grit_cli.task.env import GraspEnv

    inputs, cfg = plan.inputs, plan.cfg
    kernels = None
    if plan.backend == "warp":
        kernels = Path(warp_runtime.init().config.kernel_cache_dir)
    before = _size(kernels)
    console.log(f"warm-up: {plan.backend} on {plan.device}, {len(inputs.objects)} objects, "
                f"{len(inputs.templates)} grasp types, {plan.per_rank} worlds")  # fmt: skip
    t0 = time.perf_counter()
    phases: dict[str, float] = {}

    def phase(name: str, what: str) -> None:  # logged as each ends: a cold start that runs long says where
        phases[name] = time.perf_counter() - t0 - sum(phases.values())
        console.log(f"warm-up: {what} in {phases[name]:.1f} s")

    env = GraspEnv(inputs.hand, inputs.templates, inputs.objects, cfg.task, num_envs=plan.per_rank,
                   backend=plan.backend, device=plan.device, seed=0)  # fmt: skip
    sync(env.device)
    phase("env_build_s", "environment built (scene, backend, the forward kernels)")
    gen = torch.Generator(device=env.device).manual_seed(0)
    actions = torch.empty(env.num_envs, env.num_actions, device=env.device)
    env.step(actions.uniform_(-1, 1, generator=gen))
    sync(env.device)
    phase("first_step_s", "first env step (the step kernels, graph capture)")
    for _ in range(2):
        env.step(actions.uniform_(-1, 1, generator=gen))
    env.reset(torch.ones(env.num_envs, dtype=torch.bool, device=env.device))
    env.step(actions.uniform_(-1, 1, generator=gen))
    sync(env.device)
    phase("steps_and_reset_s", "more steps and a reset of every world")
    origin = env.sim.get("site_xpos")[:, :1].contiguous()  # any points and directions compile the kernels
    env.sim.rays(origin, torch.nn.functional.normalize(torch.ones_like(origin), dim=-1))
    sync(env.device)
    phase("rays_s", "ray casts (the student's depth camera)")
    aot = {}
    if cuda_arch is not None:
        modules, errors = warp_runtime.compile_loaded_for_arch(cuda_arch, warp_runtime.compile_threads())
        arch = f"sm_{cuda_arch}"
        phase("cuda_arch_s", f"{modules - len(errors)} of {modules} kernel modules compiled for {arch}")
        if modules == 0 or len(errors) == modules:
            first = next(iter(errors.values()), "no module was loaded")
            raise WorkFailed(f"no kernel module compiled for {arch}: {first}")
        if errors:
            name, message = next(iter(errors.items()))
            console.warn(f"{len(errors)} of {modules} modules did not compile for {arch} (the card compiles "
                         f"them at its first launch), e.g. {name}: {message}")  # fmt: skip
        aot = {"cuda_arch": cuda_arch, "cuda_arch_modules": modules, "cuda_arch_errors": errors}
    seconds = sum(phases.values())  # the phases tile the warm-up
    after = _size(kernels)
    scene = cache_file(scene_key(inputs.hand, inputs.objects, cfg.task.physics))
    return {
        "backend": plan.backend,
        "device": plan.device,
        "num_envs": plan.per_rank,
        "seconds": seconds,
        **phases,
        "scene_cache": str(scene) if scene.is_file() else None,
        "scene_cache_bytes": scene.stat().st_size if scene.is_file() else 0,
        "kernel_cache": str(kernels) if kernels else None,
        "kernel_cache_bytes": after[0],
        "kernel_cache_files": after[1],
        "kernel_cache_new_files": after[1] - before[1],
        "cache_dir": str(paths.cache_dir()),
        **aot,
    }


def format_warmup(s: dict[str, Any]) -> str:
    lines = [f"warmed up in {s['seconds']:.1f} s ({s['backend']} on {s['device']}, {s['num_envs']} worlds; "
             f"environment built in {s['env_build_s']:.1f} s)",
             f"scene cache:  {s['scene_cache'] or 'not written'} "
             f"({s['scene_cache_bytes'] / 1e6:.1f} MB)"]  # fmt: skip
    if s["kernel_cache"]:
        lines.append(f"warp kernels: {s['kernel_cache']} ({s['kernel_cache_bytes'] / 1e6:.1f} MB in "
                     f"{s['kernel_cache_files']} files, {s['kernel_cache_new_files']} new)")  # fmt: skip
    else:
        lines.append("warp kernels: none (the cpu backend compiles no kernels)")
    if "cuda_arch" in s:
        done = s["cuda_arch_modules"] - len(s["cuda_arch_errors"])
        lines.append(f"for sm_{s['cuda_arch']}: {done} of {s['cuda_arch_modules']} modules compiled in "
                     f"{s['cuda_arch_s']:.1f} s, in the same cache")  # fmt: skip
    lines.append(
        f"ship {s['cache_dir']} (GRIT_CACHE) with the job; with WARP_CACHE_PATH set, that folder too"
    )
    return "\n".join(lines)
