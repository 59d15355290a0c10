"""Evaluation (the paper's Sec. "Experiments"): the 8-direction x 30-trial protocol per object and
taxonomy, the paper's metrics, its tables and figures, videos, shards and comparisons."""

from grit_cli.eval.combine import run_compare, run_merge
from grit_cli.eval.run import EvalConfig, EvalOptions, run_eval
from grit_cli.eval.trials import Trials, read_trials
from grit_cli.task.config import ProtocolConfig
from grit_cli.task.protocol import run_protocol

__all__ = [
    "EvalConfig",
    "EvalOptions",
    "ProtocolConfig",
    "Trials",
    "read_trials",
    "run_compare",
    "run_eval",
    "run_merge",
    "run_protocol",
]
