"""Evaluation (the paper's Sec. "Experiments"): the 8-direction x 30-trial protocol per object and
taxonomy, the paper's metrics, its tables and figures, videos, shards and comparisons.

The names below load on first use, so that `grit_cli.eval.config` (what the command line reads) does
not import torch and MuJoCo with the package.
"""

import importlib

_HOMES = {
    "EvalConfig": "grit_cli.eval.config",
    "EvalOptions": "grit_cli.eval.config",
    "ProtocolConfig": "grit_cli.task.config",
    "Trials": "grit_cli.eval.trials",
    "read_trials": "grit_cli.eval.trials",
    "run_compare": "grit_cli.eval.combine",
    "run_merge": "grit_cli.eval.combine",
    "run_eval": "grit_cli.eval.run",
    "run_protocol": "grit_cli.task.protocol",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'grit_cli.eval' has no attribute '{name}'")
    return getattr(importlib.import_module(_HOMES[name]), name)
