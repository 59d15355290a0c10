"""Per-iteration training metrics: episode statistics on the device, the table, and metrics.h5.

The environment reports, in every step, sums over the episodes that ended in it (the TRAINED
measurements of grit_cli.task.episode: success, precision, MJE, ...); `EpisodeStats` adds them up
on the device without host synchronization and
turns them into rates once per iteration (across torchrun ranks when distributed). `MetricsTable`
holds one row per completed iteration and writes metrics.h5 (layout in grit_cli/artifacts.py).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import torch

from grit_cli.artifacts import TEACHER, atomic_path, h5_stamp, open_h5, reading
from grit_cli.task.episode import TRAINED, TYPE_KEYS

# extras["episode"] keys of GraspEnv (EpisodeTracker.sums); returns and lengths are our own, per world
EPISODE_SUMS = (
    "count",
    *(k for m in TRAINED for k in ((m.name, m.count) if m.mean == "defined" else (m.name,))),
    "success_2_3",
    "count_2_3",
)
RATE_NAMES = {m.name: m.train for m in TRAINED}
INDEX_COLUMNS = ("iteration", "env_steps")


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else math.nan


class EpisodeStats:
    """Sums over one iteration's steps, kept on the device.

    With `types` (the grasp types' slugs) and `groups` (group name -> (K,) bool mask), the environment's
    per-type sums (extras["episode"]["per_type"]: count, then TYPE_KEYS, by type) become per-type and
    per-group rates: `type/<slug>/<key>`, `group/<name>/<key>`.
    """

    def __init__(self, num_envs: int, device: torch.device | str, types: tuple[str, ...] = (),
                 groups: dict[str, torch.Tensor] | None = None):  # fmt: skip
        self.device = torch.device(device)
        self.ret = torch.zeros(num_envs, device=self.device)
        self.length = torch.zeros(num_envs, device=self.device)
        self.reward_keys: list[str] = []
        self.types = tuple(types)
        self.groups = {k: v.to(self.device).float() for k, v in (groups or {}).items()}
        self.clear()

    def clear(self) -> None:
        self.ep = torch.zeros(len(EPISODE_SUMS) + 2, device=self.device)  # + returns, lengths
        self.rew = torch.zeros(len(self.reward_keys), device=self.device)
        self.per_type = torch.zeros(1 + len(TYPE_KEYS), len(self.types), device=self.device)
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
        # return and length over the episodes the env counts (it leaves out those begun part way)
        counted = ep["counted"].to(self.device).float().reshape(-1) if "counted" in ep else d
        sums += [(self.ret * counted).sum(), (self.length * counted).sum()]
        self.ep = self.ep + torch.stack(sums)
        if self.types and "per_type" in ep:
            self.per_type = self.per_type + ep["per_type"].to(self.device).float()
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
        vec = torch.cat((self.ep, self.rew / max(self.steps, 1), self.per_type.reshape(-1)))
        if world_size > 1:
            torch.distributed.all_reduce(vec)
        v = vec.cpu().numpy().astype(np.float64)
        per_type = v[len(v) - self.per_type.numel() :].reshape(self.per_type.shape)
        v = v[: len(v) - self.per_type.numel()]
        e = dict(zip((*EPISODE_SUMS, "return", "length"), v[: len(EPISODE_SUMS) + 2], strict=True))
        out = {}
        for m in TRAINED:
            out[f"train/{m.train}"] = _ratio(e[m.name], e[m.count])
            if m.name == "success":  # beside it, the success of the 2-3 finger grasp types
                out["train/success_rate_2_3"] = _ratio(e["success_2_3"], e["count_2_3"])
        out["train/episode_return"] = _ratio(e["return"], e["count"])
        out["train/episode_length"] = _ratio(e["length"], e["count"])
        out["train/episodes"] = e["count"]
        for k, x in zip(self.reward_keys, v[len(EPISODE_SUMS) + 2 :], strict=True):
            out[k] = x / world_size
        out.update(type_rates(per_type, self.types, {k: g.cpu().numpy() for k, g in self.groups.items()}))
        self.clear()
        return out


def type_rates(
    per_type: np.ndarray, types: tuple[str, ...], groups: dict[str, np.ndarray]
) -> dict[str, float]:
    """Per-type and per-group means from per-type sums (count, then TYPE_KEYS) of finished episodes."""
    out: dict[str, float] = {}
    if not types:
        return out
    count, sums = per_type[0], per_type[1:]
    for name, mask in groups.items():
        n = float((count * mask).sum())
        out[f"group/{name}/episodes"] = n
        for k, row in zip(TYPE_KEYS, sums, strict=True):
            out[f"group/{name}/{_rate_name(k)}"] = _ratio(float((row * mask).sum()), n)
    for i, slug in enumerate(types):
        out[f"type/{slug}/episodes"] = float(count[i])
        for k, row in zip(TYPE_KEYS, sums, strict=True):
            out[f"type/{slug}/{_rate_name(k)}"] = _ratio(float(row[i]), float(count[i]))
    return out


def window_means(rows: list[dict[str, float]], prefix: str, window: int = 50) -> dict[str, dict[str, float]]:
    """Episode-weighted means of the `<prefix>/<name>/<key>` columns over the last `window` rows:
    name -> {key: mean, "episodes": n}. Single iterations see few episodes of each grasp type."""
    out: dict[str, dict[str, float]] = {}
    names = sorted({k.split("/")[1] for r in rows[-window:] for k in r if k.startswith(prefix + "/")})
    for name in names:
        acc: dict[str, float] = {}
        n_total = 0.0
        for r in rows[-window:]:
            n = r.get(f"{prefix}/{name}/episodes", 0.0)
            if not n or not math.isfinite(n):
                continue
            n_total += n
            for k in TYPE_KEYS:
                v = r.get(f"{prefix}/{name}/{_rate_name(k)}", math.nan)
                if math.isfinite(v):
                    acc[k] = acc.get(k, 0.0) + v * n
        out[name] = {_rate_name(k): _ratio(acc.get(k, math.nan), n_total) for k in TYPE_KEYS}
        out[name]["episodes"] = n_total
    return out


def _rate_name(key: str) -> str:
    """The name of a measurement's mean in metrics.h5 (success_rate for success)."""
    return RATE_NAMES.get(key, key)


def type_table(means: dict[str, dict[str, float]], title: str = "grasp type") -> str:
    """A plain-text table of `window_means` (the end of a training run)."""
    head = f"{title:28s} {'episodes':>8s} {'success':>8s} {'lift cm':>8s} {'alpha_mimic':>12s} {'r_o':>7s}"
    lines = [head, "-" * len(head)]
    for name, m in means.items():
        lines.append(f"{name[:28]:28s} {m['episodes']:8.0f} {100 * m['success_rate']:7.1f}% "
                     f"{100 * m['lift_height']:8.2f} {m['alpha_mimic']:12.3f} {m['r_o']:7.3f}")  # fmt: skip
    return "\n".join(lines)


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
    with open_h5(p, TEACHER) as f, reading(p, "it is rewritten at the run's next checkpoint (--resume)"):
        cols = json.loads(f.attrs["columns"])
        return {c: f[c][()] for c in cols}
