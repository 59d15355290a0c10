"""Warp started the one way grit starts it: quiet, with its kernel cache where paths.warp_cache_dir() says."""

from __future__ import annotations

import contextlib
import functools
import io
import os
import sys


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
    with contextlib.redirect_stdout(io.StringIO()), _quiet_stderr():  # the banner goes to stdout
        wp.init()
    return wp
