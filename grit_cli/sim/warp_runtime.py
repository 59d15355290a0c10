"""Warp started the one way grit starts it: quiet, with its kernel cache where paths.warp_cache_dir() says."""

from __future__ import annotations

import contextlib
import functools
import inspect
import io
import os
import re
import sys
from concurrent.futures import Future, ThreadPoolExecutor


@contextlib.contextmanager
def _quiet_stderr():
    """Silence fd 2 for the block: warp's native library writes a "no CUDA driver" line to stderr on
    machines without a GPU, which says nothing about our work."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (captured by a test runner): nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


@functools.cache
def init():
    """Import and initialize warp once per process; returns the module."""
    import warp as wp

    from grit_cli import paths

    folder = paths.warp_cache_dir()
    if folder is not None:  # read by wp.init(); a version subfolder is added below it
        wp.config.kernel_cache_dir = str(folder)
    wp.config.log_level = wp.LOG_WARNING  # no per-module load lines (warp 1.19 has no config.quiet)
    # a card's modules as cubins whatever its driver (warp picks PTX when the driver is newer than its
    # toolkit, and then finds no cubin a cache prepared elsewhere holds); an arch NVRTC lacks gets PTX still.
    # Not part of the module hashes, so a cache stays valid.
    if wp.config.cuda_output is None:
        wp.config.cuda_output = "cubin"
    with contextlib.redirect_stdout(io.StringIO()), _quiet_stderr():  # the banner goes to stdout
        wp.init()
    return wp


def compile_threads() -> int:
    """Threads that compile warp's modules ahead of the first step: GRIT_WARP_COMPILE_THREADS, default one per
    core up to 16; 0 or 1 compiles each module at its first launch, one after the other (warp's own way)."""
    value = os.environ.get("GRIT_WARP_COMPILE_THREADS", "")
    return int(value) if value.strip().isdigit() else min(16, os.cpu_count() or 1)


@contextlib.contextmanager
def _compile_pool(threads: int, name: str):
    """A thread pool for module builds; leaving the block waits for them, and an error in it (Ctrl-C)
    drops the queued builds instead of waiting for them."""
    pool = ThreadPoolExecutor(max_workers=max(1, threads), thread_name_prefix=name)
    try:
        yield pool
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


@contextlib.contextmanager
def compile_ahead(device, threads: int):
    """Run the block as a dry run that compiles: each warp launch in it loads its kernel's module (compiled,
    or read from the kernel cache) on a pool of `threads`, and executes nothing; a conditional loop runs
    its body once. Leaving the block waits for the compiles.

    Warp compiles a module at its first launch, so the 57 modules of a step compile one after the other:
    the bulk of a cold start (NVRTC took 19 minutes for them, for sm_90, on the loaded 2-core development
    machine; BENCHMARKS.md). Their compiles are independent. What the block writes (copies, scans) is
    garbage: run it on scratch data. A module not ready when the real launch comes (a generic kernel, one
    whose module changed) loads there as usual.
    """
    import warp as wp
    from warp._src import context

    real = {name: getattr(wp, name) for name in ("launch", "launch_tiled", "capture_while", "capture_if")}
    signature = inspect.signature(real["launch"])
    seen: dict[tuple, tuple[object, Future]] = {}

    def launch(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        kernel, block_dim = bound.arguments["kernel"], bound.arguments.get("block_dim")
        if kernel.is_generic:  # its overload comes from the arguments: launch it for real
            return real["launch"](*args, **kwargs)
        if context._normalize_launch_dim(bound.arguments["dim"])[1] == 0:  # warp loads nothing for these
            return
        stream = bound.arguments.get("stream")
        dev = stream.device if stream is not None else wp.get_device(bound.arguments.get("device"))
        block_dim = context._resolve_launch_block_dim(dev, block_dim)
        key = (id(kernel.module), dev.alias, block_dim)
        if key not in seen:
            seen[key] = kernel.module, pool.submit(kernel.module.load, dev, block_dim)

    def launch_tiled(*args, **kwargs):  # block_dim is a required keyword; the tile dim changes no module
        return launch(*args, **kwargs)

    def capture_while(condition, while_body, stream=None, **kwargs):
        if callable(while_body):
            while_body(**kwargs)

    def capture_if(condition, on_true=None, on_false=None, stream=None, **kwargs):
        for branch in (on_true, on_false):
            if callable(branch):
                branch(**kwargs)

    patched = {"launch": launch, "launch_tiled": launch_tiled, "capture_while": capture_while,
               "capture_if": capture_if}  # fmt: skip
    for name, fn in patched.items():
        setattr(wp, name, fn)
    try:
        with _compile_pool(threads, "warp-compile") as pool, wp.ScopedDevice(device):
            yield
    finally:
        for name, fn in real.items():
            setattr(wp, name, fn)
    for module, future in seen.values():
        if future.exception() is not None:  # warp keeps a failed build's error: clear it, the real launch
            module.mark_modified()  # retries (and reports) the build


NOSLIP_PER_WORLD_KERNELS = ("_noslip_factor_m", "_noslip_solve")
"""mujoco_warp's noslip kernels launched one thread per world (their keys start so)."""
SWEEP_KERNEL = NOSLIP_PER_WORLD_KERNELS[1]
"""mujoco_warp's noslip Gauss-Seidel sweep, whose launches `physics.noslip_sweep = "block"` replaces."""


@contextlib.contextmanager
def launch_block_dims(block_dims: dict[str, int], noslip_sweep: tuple[object, int] | None = None):
    """Within the block, warp launches of kernels whose key starts with a key of `block_dims` and that
    name no block size get that one (mujoco_warp launches them at warp's default), and with `noslip_sweep`
    = (kernel, threads) mujoco_warp's noslip sweep launches that kernel instead (grit's block-per-world
    sweep, `noslip_sweep.py`: same parameters) with that many threads a world. A launch inside a graph
    capture keeps its block size and kernel in the graph, so wrapping the capture is enough."""
    import warp as wp

    if not block_dims and noslip_sweep is None:
        yield
        return
    from warp._src import context

    inner, inner_tiled = wp.launch, wp.launch_tiled  # compile_ahead's dry-run launches, when inside it
    signature = inspect.signature(context.launch)

    def launch(kernel, *args, **kwargs):
        if noslip_sweep is not None and kernel.key.startswith(SWEEP_KERNEL):
            bound = signature.bind(kernel, *args, **kwargs).arguments
            dim, (sweep, threads) = bound["dim"], noslip_sweep
            nworld = dim if isinstance(dim, int) else dim[0]
            return inner_tiled(
                sweep, dim=[nworld], inputs=bound.get("inputs"), outputs=bound.get("outputs"),
                block_dim=threads, device=bound.get("device"), stream=bound.get("stream"),
            )  # fmt: skip
        if kwargs.get("block_dim") is None:
            for prefix, block_dim in block_dims.items():
                if kernel.key.startswith(prefix):
                    kwargs["block_dim"] = block_dim
                    break
        return inner(kernel, *args, **kwargs)

    wp.launch = launch
    try:
        yield
    finally:
        wp.launch = inner


def parse_cuda_arch(text: str) -> int:
    """'90', 'sm_90' or 'sm90' -> 90, an architecture the NVRTC of warp's wheel compiles for."""
    m = re.fullmatch(r"(?:sm_?)?(\d+)", text.strip().lower())
    archs = _nvrtc_archs()
    if m is None or int(m.group(1)) not in archs:
        supported = ", ".join(map(str, sorted(archs))) or "none (this warp has no NVRTC)"
        raise ValueError(f"{text!r} is not a CUDA architecture warp compiles for: use one of {supported} "
                         "(90: H100, H200)")  # fmt: skip
    return int(m.group(1))


def _nvrtc_archs() -> set[int]:
    init()
    from warp._src import context

    return set(context.runtime.nvrtc_supported_archs)


def compile_loaded_for_arch(arch: int, threads: int) -> tuple[int, dict[str, str]]:
    """Compile every module this process has loaded (on any device) for CUDA `arch` into the kernel cache,
    on a pool of `threads`; returns the number of modules and {name: error} of those that failed.

    A card's launch at warp's default block size looks its module up by a hash of the source and options,
    not of the device that first loaded it, so the cubins written here are what that launch would compile
    (NVRTC ships with warp's wheel and needs no GPU). Launches with their own block size (mujoco_warp's
    tiled Cholesky, broadphase and contact sort) hash differently, since the CPU runs every kernel with a
    block of 1, and still compile on the card: 9 modules on an H200 for the 30-type scene (BENCHMARKS.md)."""
    wp = init()
    from warp._src import context

    modules = [m for m in list(context.user_modules.values()) if m.execs]
    with _compile_pool(threads, "warp-aot") as pool:
        futures = {m.name: pool.submit(wp.compile_aot_module, m, arch=arch) for m in modules}
    errors = {name: str(f.exception()) for name, f in futures.items() if f.exception() is not None}
    return len(modules), errors
