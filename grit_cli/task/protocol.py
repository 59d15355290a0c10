"""The paper's evaluation protocol (Sec. "Evaluating Generalization to Novel Objects", Fig. 3).

Per object and taxonomy: the wrist approaches from `directions` azimuths 360/directions degrees
apart at one elevation, the object's pose fixed; each direction is tried `trials` times from
initial wrist positions the environment randomizes (standoff and position noise). A trial is
(object, taxonomy, direction, trial); the full list is in a canonical order, so `--shard i/n`
splits it deterministically into contiguous blocks.

Trials run on all worlds at once. World w shows object w % nobject, so each object's trials are
dealt (in a seeded random order, which mixes taxonomies and directions in every round) to the
worlds showing it; a world starts its next trial when its episode ends. The trial's taxonomy and
approach are the env's next trial (`GraspEnv.next_trials`) before the reset that starts it, and its
measurements (grit_cli.task.episode's TRIAL_KEYS) come from `env.last_episode` in the step where it
ends. grit eval (grit_cli.eval) and distillation's closing check both run it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import torch

from grit_cli.task.config import ProtocolConfig
from grit_cli.task.episode import TRIAL_KEYS


class Policy(Protocol):
    """Actions (W, 7 + D) in [-1, 1] from the env's observations; may offer `bind(env)` and `reset(done)`."""

    def __call__(self, obs: Any) -> torch.Tensor: ...


def reset_policy(policy: Any, done: torch.Tensor) -> None:
    """Clear a recurrent policy's memory in the worlds that start a new episode."""
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(done)


@dataclasses.dataclass(frozen=True)
class TrialStart:
    """What fixes the episodes the worlds start next: (W,) tensors on the env's device, None where the
    env draws it as in training."""

    taxonomy: torch.Tensor | None = None
    """Template index (long)."""
    azimuth: torch.Tensor | None = None
    """Approach azimuth (rad)."""
    elevation: torch.Tensor | None = None
    """Approach elevation above the table plane (rad)."""
    yaw: torch.Tensor | None = None
    """Object yaw about the table normal (rad)."""
    key: torch.Tensor | None = None
    """Keys the random draws of the start (wrist offset, standoff, roll; long): a trial starts the same
    way whatever world, batch or shard runs it."""


def make_trials(taxonomies: Sequence[Sequence[int]], cfg: ProtocolConfig) -> dict[str, np.ndarray]:
    """The full trial list: for object o, every taxonomy index of taxonomies[o] x direction x trial."""
    pairs_obj = np.repeat(np.arange(len(taxonomies)), [len(t) for t in taxonomies])
    pairs_tax = (
        np.concatenate([np.asarray(t, np.int64) for t in taxonomies]) if len(taxonomies) else pairs_obj
    )
    per = cfg.directions * cfg.trials
    n = len(pairs_obj) * per
    return {
        "object": np.repeat(pairs_obj, per),
        "taxonomy": np.repeat(pairs_tax, per),
        "direction": np.tile(np.repeat(np.arange(cfg.directions), cfg.trials), len(pairs_obj)),
        "trial": np.tile(np.arange(cfg.trials), cfg.directions * len(pairs_obj)),
        "index": np.arange(n),
    }


def parse_shard(text: str) -> tuple[int, int]:
    """'i/n' -> (i, n) with 0 <= i < n; ValueError otherwise."""
    i, n = (int(x) for x in text.split("/"))
    if not (n >= 1 and 0 <= i < n):
        raise ValueError(text)
    return i, n


def shard(trials: dict[str, np.ndarray], i: int, n: int) -> dict[str, np.ndarray]:
    """Contiguous block i of n of the canonical trial list (block sizes differ by at most one)."""
    N = len(trials["index"])
    lo, hi = (N * i) // n, (N * (i + 1)) // n
    return {k: v[lo:hi] for k, v in trials.items()}


def deal(objects: np.ndarray, world_object: np.ndarray, seed: int) -> np.ndarray:
    """Queue (W, R) of trial rows per world (-1: none), each object's rows shuffled over its worlds."""
    rng = np.random.default_rng(seed)
    world_of = np.zeros(len(objects), np.int64)
    round_of = np.zeros(len(objects), np.int64)
    by_object = np.argsort(objects, kind="stable")
    uniq, first, count = np.unique(objects[by_object], return_index=True, return_counts=True)
    worlds_sorted = np.argsort(world_object, kind="stable")
    wu, wfirst, wcount = np.unique(world_object[worlds_sorted], return_index=True, return_counts=True)
    where = dict(zip(wu.tolist(), zip(wfirst.tolist(), wcount.tolist(), strict=True), strict=True))
    for o, f, c in zip(uniq.tolist(), first.tolist(), count.tolist(), strict=True):
        if o not in where:
            raise ValueError(f"no world shows object {o}")
        wf, wc = where[o]
        worlds = worlds_sorted[wf : wf + wc]
        rows = rng.permutation(by_object[f : f + c])
        k = np.arange(c)
        world_of[rows], round_of[rows] = worlds[k % wc], k // wc
    R = int(round_of.max()) + 1 if len(objects) else 0
    queue = np.full((len(world_object), R), -1, np.int64)
    queue[world_of, round_of] = np.arange(len(objects))
    return queue


def world_count(nobject: int, ntrials: int, cap: int) -> int:
    """Worlds for a run: a multiple of nobject, every trial at once if `cap` allows, never under nobject."""
    w = math.ceil(min(ntrials, cap) / nobject) * nobject
    if w > cap:
        w = (cap // nobject) * nobject
    return max(w, nobject)


# the trial list's columns that a result repeats (object: as given, an index into the env's objects)
SCHEDULE = ("object", "taxonomy", "direction", "trial", "index")


@dataclasses.dataclass
class ProtocolResult:
    # per trial: SCHEDULE, the TRIAL_KEYS measured, and world, azimuth, elevation, seed
    columns: dict[str, np.ndarray]
    seconds: float  # wall time of the protocol loop (after warm-up)
    env_steps: int  # environment steps (each steps every world)
    num_envs: int


def run_protocol(
    env,
    policy: Policy,
    trials: dict[str, np.ndarray],
    cfg: ProtocolConfig,
    seed: int,
    progress: Callable[[int], None] | None = None,
    recorder=None,
    check_every: int = 10,
) -> ProtocolResult:
    """Run `trials` (columns object, taxonomy (template index), direction, trial, index) on `env`."""
    dev, W = env.device, env.num_envs
    N = len(trials["index"])
    if hasattr(policy, "bind"):
        policy.bind(env)
    queue = deal(trials["object"], env.world_object.cpu().numpy(), seed)
    R = queue.shape[1]
    queue = torch.as_tensor(np.pad(queue, ((0, 0), (0, 2)), constant_values=-1), device=dev)
    tax_of = torch.as_tensor(trials["taxonomy"], dtype=torch.long, device=dev)
    az_of = torch.as_tensor(
        trials["direction"] * (2 * math.pi / cfg.directions), dtype=torch.float32, device=dev
    )
    # a trial's random start (wrist offset, standoff, roll) is keyed by the seed and its index
    key_of = torch.as_tensor(trials["index"], dtype=torch.long, device=dev) + seed * 1_000_003
    worlds = torch.arange(W, device=dev)
    el = torch.full((W,), math.radians(cfg.elevation_deg), device=dev)
    yaw = torch.full((W,), math.radians(cfg.object_yaw_deg), device=dev)

    def force(rows: torch.Tensor) -> None:
        safe = rows.clamp_min(0)  # idle worlds (row -1) repeat a valid command; their results are dropped
        env.next_trials(TrialStart(tax_of[safe], az_of[safe], el, yaw, key_of[safe]))

    cur = queue[:, 0].clone()
    force(cur)
    zero = torch.zeros(W, env.num_actions, device=dev)
    for _ in range(cfg.warmup_steps):
        env.step(zero)
    everything = torch.ones(W, dtype=torch.bool, device=dev)
    env.start()
    reset_policy(policy, everything)
    # measurements of trial row r land in results[r]; row N is where idle worlds write
    results = torch.full((N + 1, len(TRIAL_KEYS)), math.nan, device=dev)
    started = torch.zeros((N + 1, 4), device=dev)  # world, commanded tax, azimuth, elevation

    def mark_started(mask: torch.Tensor) -> None:
        rows = torch.where(mask & (cur >= 0), cur, N)
        info = torch.stack((worlds.float(), env.cmd.tax.float(), env.cmd.azimuth, env.cmd.elevation), -1)
        started[rows] = info

    mark_started(everything)
    if recorder is not None:
        recorder.begin(cur)
    ptr = torch.zeros(W, dtype=torch.long, device=dev)
    nxt = queue[:, 1].clone()
    force(nxt)
    obs = env.get_observations()
    max_steps = (R + 1) * env.max_episode_length + check_every
    done_total, steps = 0, 0
    t0 = time.perf_counter()
    while True:
        if recorder is not None:
            recorder.capture(env)
        with torch.no_grad():
            actions = policy(obs)
        obs, _, done, _ = env.step(actions)
        d = done.bool()
        reset_policy(policy, d)
        if recorder is not None:
            recorder.finish(d)
        rows = torch.where(d & (cur >= 0), cur, N)
        results[rows] = torch.stack([env.last_episode[k] for k in TRIAL_KEYS], -1)
        # the worlds that ended were reset by the step into their next trial (nxt)
        ptr += d.long()
        cur = torch.where(d, nxt, cur)
        mark_started(d)
        nxt = queue[worlds, (ptr + 1).clamp(max=R + 1)]
        force(nxt)
        steps += 1
        if steps % check_every == 0:
            remaining = int((cur >= 0).sum())
            finished = int(torch.isfinite(results[:N, 0]).sum())
            if progress is not None:
                progress(finished - done_total)
            done_total = finished
            if remaining == 0:
                break
            if steps > max_steps:
                raise RuntimeError(f"protocol did not finish in {max_steps} steps ({remaining} worlds busy)")
    seconds = time.perf_counter() - t0
    cols = {k: trials[k] for k in SCHEDULE}
    res = results[:N].cpu().numpy()
    for j, k in enumerate(TRIAL_KEYS):
        cols[k] = res[:, j]
    st = started[:N].cpu().numpy()
    cols["world"], cols["azimuth"], cols["elevation"] = st[:, 0].round().astype(np.int32), st[:, 2], st[:, 3]
    cols["seed"] = np.full(N, seed)
    bad = np.flatnonzero(st[:, 1].round() != trials["taxonomy"])
    if len(bad):
        raise RuntimeError(
            f"trial {int(trials['index'][bad[0]])} ran taxonomy {st[bad[0], 1]:.0f}, "
            f"not {trials['taxonomy'][bad[0]]}"
        )
    return ProtocolResult(cols, seconds, steps, W)
