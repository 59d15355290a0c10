"""The training progress line: iteration, env steps/s, success rate, mean reward, time left.

On a terminal it is the status of a rich progress bar; otherwise (logs, CI) a plain line on stderr
at most every `interval_s` seconds, and always for the first and the last iteration.
"""

from __future__ import annotations

import math
import time

from grit_cli import console


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{sec:02d}s" if m else f"{sec}s"


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:.1f}%"


def _num(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.2f}"


def describe(row: dict[str, float], left_s: float, compact: bool = False) -> str:
    """One human line of an iteration's metrics (`compact`: for the status of a progress bar)."""
    env = row.get("perf/env_steps_per_s", math.nan)
    if compact:
        env_txt = f" (env {env:,.0f})" if math.isfinite(env) else ""
        return (f"{row['perf/total_steps_per_s']:,.0f} steps/s{env_txt} success "
                f"{_pct(row['train/success_rate'])} reward {_num(row['train/episode_return'])} "
                f"left {_duration(left_s)}")  # fmt: skip
    env_txt = f" (env alone {env:,.0f})" if math.isfinite(env) else ""
    return (
        f"{row['env_steps']:,} steps  {row['perf/total_steps_per_s']:,.0f} steps/s{env_txt}  "
        f"success {_pct(row['train/success_rate'])}  reward {_num(row['train/episode_return'])}  "
        f"left {_duration(left_s)}"
    )


class ProgressLine:
    """Shows each finished iteration; `close()` when training stops."""

    def __init__(self, start_it: int, iterations: int, time_limit_s: float, interval_s: float, enabled: bool):
        self.start_it, self.total = start_it, iterations
        self.time_limit_s = time_limit_s
        self.interval_s = interval_s
        self.enabled = enabled and not console.mode.quiet
        self.t0 = time.monotonic()
        self.last_line = -math.inf
        self._bar = None
        if self.enabled and console.err.is_terminal:
            self._ctx = console.progress("train", iterations)
            self._bar = self._ctx.__enter__()

    def left_s(self, done: int) -> float:
        """Seconds left: the iterations still to run at the mean pace so far, or the time limit's rest."""
        elapsed = time.monotonic() - self.t0
        left = elapsed / max(done, 1) * (self.total - done)
        if self.time_limit_s > 0:
            left = min(left, max(self.time_limit_s - elapsed, 0.0))
        return left

    def update(self, row: dict[str, float]) -> None:
        if not self.enabled:
            return
        it = int(row["iteration"])
        done = it + 1 - self.start_it
        if self._bar is not None:
            self._bar(1, describe(row, self.left_s(done), compact=True))
            return
        text = describe(row, self.left_s(done))
        now = time.monotonic()
        if done == 1 or done >= self.total or now - self.last_line >= self.interval_s:
            console.log(f"iteration {it + 1} ({done}/{self.total})  {text}")
            self.last_line = now

    def close(self) -> None:
        if self._bar is not None:
            self._ctx.__exit__(None, None, None)
            self._bar = None
