"""Per-iteration training metrics: episode statistics on the device, the table, and metrics.h5.

The environment reports, in every step, sums over the episodes that ended in it (success,
precision, MJE, ...); `EpisodeStats` adds them up on the device without host synchronization and
turns them into rates once per iteration (across torchrun ranks when distributed). `MetricsTable`
holds one row per completed iteration and writes metrics.h5 (layout in grit_cli/artifacts.py).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from grit_cli.artifacts import TEACHER, atomic_path, h5_stamp, open_h5

# extras["episode"] keys of GraspEnv, and our own per-world returns and lengths
EPISODE_SUMS = (
    "count", "success", "precision", "precision_count", "mje", "mje_count", "lift_height", "failed",
    "success_2_3", "count_2_3",
)  # fmt: skip
INDEX_COLUMNS = ("iteration", "env_steps")


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else math.nan


class EpisodeStats:
    """Sums over one iteration's steps, kept on the device."""

    def __init__(self, num_envs: int, device: torch.device | str):
        self.device = torch.device(device)
        self.ret = torch.zeros(num_envs, device=self.device)
        self.length = torch.zeros(num_envs, device=self.device)
        self.reward_keys: list[str] = []
        self.clear()

    def clear(self) -> None:
        self.ep = torch.zeros(len(EPISODE_SUMS) + 2, device=self.device)  # + returns, lengths
        self.rew = torch.zeros(len(self.reward_keys), device=self.device)
        self.steps = 0

    def step(self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict) -> None:
        """Add one environment step (tensors of the runner's device; no host sync)."""
        d = dones.float().reshape(-1)
        # new tensors instead of in-place updates: this runs under torch.inference_mode()
        self.ret = self.ret + rewards.reshape(-1)
        self.length = self.length + 1.0
        ep = extras.get("episode", {})
        sums = [ep[k].to(self.device).float() if k in ep else torch.zeros((), device=self.device)
                for k in EPISODE_SUMS]  # fmt: skip
        sums += [(self.ret * d).sum(), (self.length * d).sum()]
        self.ep = self.ep + torch.stack(sums)
        self.ret = self.ret * (1.0 - d)
        self.length = self.length * (1.0 - d)
        log = extras.get("log", {})
        keys = [k.strip("/") for k in log]
        if keys != self.reward_keys:
            if self.steps:  # the formulation's terms are fixed, so this is the first step only
                raise ValueError(f"the environment's logged terms changed: {self.reward_keys} -> {keys}")
            self.reward_keys = keys
            self.rew = torch.zeros(len(keys), device=self.device)
        if keys:
            self.rew = self.rew + torch.stack([torch.as_tensor(v, device=self.device).float().mean()
                                               for v in log.values()])  # fmt: skip
        self.steps += 1

    def summary(self, world_size: int = 1) -> dict[str, float]:
        """Rates of the iteration's finished episodes and mean reward terms; clears the sums."""
        vec = torch.cat((self.ep, self.rew / max(self.steps, 1)))
        if world_size > 1:
            torch.distributed.all_reduce(vec)
        v = vec.cpu().numpy().astype(np.float64)
        e = dict(zip((*EPISODE_SUMS, "return", "length"), v[: len(EPISODE_SUMS) + 2], strict=True))
        out = {
            "train/success_rate": _ratio(e["success"], e["count"]),
            "train/success_rate_2_3": _ratio(e["success_2_3"], e["count_2_3"]),
            "train/precision": _ratio(e["precision"], e["precision_count"]),
            "train/mje": _ratio(e["mje"], e["mje_count"]),
            "train/lift_height": _ratio(e["lift_height"], e["count"]),
            "train/failed_rate": _ratio(e["failed"], e["count"]),
            "train/episode_return": _ratio(e["return"], e["count"]),
            "train/episode_length": _ratio(e["length"], e["count"]),
            "train/episodes": e["count"],
        }
        for k, x in zip(self.reward_keys, v[len(EPISODE_SUMS) + 2 :], strict=True):
            out[k] = x / world_size
        self.clear()
        return out


class MetricsTable:
    """One row per completed iteration; columns appear in the order they were first seen."""

    def __init__(self, rows: list[dict[str, float]] | None = None):
        self.rows: list[dict[str, float]] = list(rows or [])

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, row: dict[str, float]) -> None:
        it = int(row["iteration"])
        if self.rows and it != int(self.rows[-1]["iteration"]) + 1:
            raise ValueError(f"metrics row for iteration {it} after {int(self.rows[-1]['iteration'])}")
        self.rows.append(dict(row))

    def truncate(self, iterations: int) -> None:
        """Keep the rows of iterations 0 .. iterations-1 (those a checkpoint covers)."""
        self.rows = [r for r in self.rows if int(r["iteration"]) < iterations]

    @property
    def columns(self) -> list[str]:
        cols = dict.fromkeys(INDEX_COLUMNS)
        for r in self.rows:
            cols.update(dict.fromkeys(r))
        return list(cols)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {}
        for c in self.columns:
            dtype = np.int64 if c in INDEX_COLUMNS else np.float64
            fill = -1 if c in INDEX_COLUMNS else math.nan
            out[c] = np.array([r.get(c, fill) for r in self.rows], dtype=dtype)
        return out

    def write(self, path: str | Path, attrs: dict | None = None) -> None:
        """Write metrics.h5 atomically (a temporary file renamed into place)."""
        import h5py

        arrays = self.arrays()
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as f:
                h5_stamp(f, TEACHER)
                f.attrs["columns"] = json.dumps(list(arrays))
                f.attrs["rows"] = len(self.rows)
                for k, v in (attrs or {}).items():
                    f.attrs[k] = v if isinstance(v, int | float | str) else json.dumps(v)
                for c, a in arrays.items():
                    f.create_dataset(c, data=a)

    @classmethod
    def read(cls, path: str | Path) -> MetricsTable:
        data = read_metrics(path)
        n = len(data["iteration"])
        return cls([{c: a[i].item() for c, a in data.items()} for i in range(n)])


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    """Every column of a metrics.h5 (a run folder or the file), by its namespaced name."""
    p = Path(path)
    if p.is_dir():
        p = p / "metrics.h5"
    with open_h5(p, TEACHER) as f:
        cols = json.loads(f.attrs["columns"])
        return {c: f[c][()] for c in cols}
