"""The outcome of an episode: the paper's success, contact precision and MJE, the terminations, and
the table of per-episode measurements that training metrics, trials.h5 and eval summaries read.

Success (Sec. "Experiments"): the object at least `success_height` above its resting height for
`success_hold` seconds without a break. Contact precision: intended (template) over all object
contacts, summed over the holding steps (the steps the object is that high). MJE: the mean joint
error, averaged over the holding steps. `EpisodeTracker` holds the running sums of every world's
episode and turns them into MEASUREMENTS when the episode ends; a new metric is an entry in
MEASUREMENTS and its value in `EpisodeTracker.measure`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np
import torch

from grit_cli.task.config import EpisodeConfig
from grit_cli.task.rewards import mje


@dataclasses.dataclass(frozen=True)
class Measurement:
    """One number per episode, how it is averaged over episodes, and where it is reported."""

    name: str
    """Key of GraspEnv.last_episode and of the extras["episode"] sums; column of trials.h5."""
    dtype: Any
    """Its trials.h5 column type."""
    mean: Literal["episodes", "defined"] = "episodes"
    """Averaged over every episode, or over those that define it (the others hold NaN)."""
    train: str = ""
    """Its training metric, train/<train> in metrics.h5 ("": none)."""
    per_type: bool = False
    """Also averaged per grasp type and group in training (type/<slug>/..., group/<name>/...)."""
    trial: bool = True
    """A column of trials.h5 (grit eval's per-trial results)."""
    summary: Literal["rate", "count", ""] = "rate"
    """In grit eval's summaries (eval.metrics.Rates): its mean, the number of episodes it holds in, or
    nothing."""
    doc: str = ""

    @property
    def count(self) -> str:
        """The extras["episode"] sum it is divided by: every ended episode, or those that define it."""
        return f"{self.name}_count" if self.mean == "defined" else "count"


MEASUREMENTS: tuple[Measurement, ...] = (
    Measurement("success", np.bool_, train="success_rate", per_type=True,
                doc="lifted >= success_height and held for success_hold"),
    Measurement("precision", np.float32, "defined", train="precision",
                doc="intended / all object contacts while holding; NaN: no contact while holding"),
    Measurement("mje", np.float32, "defined", train="mje",
                doc="the paper's mean joint error, averaged over the holding steps; NaN: never held"),
    Measurement("lift_height", np.float32, train="lift_height", per_type=True,
                doc="highest object lift above its resting height (m)"),
    Measurement("length", np.int16, summary="", doc="control steps of the episode"),
    Measurement("failed", np.bool_, train="failed_rate", summary="count",
                doc="the physics diverged (counted as unsuccessful)"),
    Measurement("alpha_mimic", np.float32, per_type=True, trial=False, summary="",
                doc="the episode's mean of the reward's joint imitation term"),
    Measurement("r_o", np.float32, per_type=True, trial=False, summary="",
                doc="the episode's mean of the reward's object (lift) term"),
    Measurement("squeeze", np.float32, train="squeeze", per_type=True, trial=False, summary="",
                doc="the engaged links' opposing force on the object at the grasp phase's last step (N, "
                    "rewards.opposing_force): 0 when they press it one way, do not touch it, or the episode "
                    "ended (or started, rsl-rl's random episode start) past that step"),
)  # fmt: skip
TRAINED = tuple(m for m in MEASUREMENTS if m.train)
TRIAL_KEYS = tuple(m.name for m in MEASUREMENTS if m.trial)
# per grasp type, over the episodes that end (training signals: which types learn)
TYPE_KEYS = tuple(m.name for m in MEASUREMENTS if m.per_type)


# ----------------------------------------------------------------------------- success, precision, MJE


def lifted(height: torch.Tensor, failed: torch.Tensor, ep: EpisodeConfig) -> torch.Tensor:
    """(W,) the object at least success_height above its rest, in a world whose physics held."""
    return (height >= ep.success_height) & ~failed


def succeeded(hold: torch.Tensor, ep: EpisodeConfig) -> torch.Tensor:
    """(W,) held for success_hold: `hold` seconds of lifting without a break, counted in control steps."""
    # the steps success_hold takes, less half a step: a float32 sum of 60 x 0.05 s is 2.9999983
    need = math.ceil(ep.success_hold / ep.control_dt - 1e-6) - 0.5
    return hold >= need * ep.control_dt


def intended_contacts(c: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(W,) object contacts of the links the template engages (c: (W, L) contacts, b: (W, L) template)."""
    return (c * b).sum(-1)


def contact_precision(intended: torch.Tensor, contacts: torch.Tensor) -> torch.Tensor:
    """Intended over all object contacts (sums over the holding steps); NaN without any contact."""
    return torch.where(contacts > 0, intended / contacts.clamp_min(1e-9), torch.nan)


def mean_mje(mje_sum: torch.Tensor, hold_steps: torch.Tensor) -> torch.Tensor:
    """MJE averaged over the holding steps; NaN if the object was never held."""
    return torch.where(hold_steps > 0, mje_sum / hold_steps.clamp_min(1.0), torch.nan)


# ----------------------------------------------------------------------------- terminations


def diverged(
    sim_failed: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor, max_qvel: float
) -> torch.Tensor:
    """(W,) the physics failed: the solver says so, a state is not finite, or a speed exceeds max_qvel."""
    failed = sim_failed | ~torch.isfinite(qpos).all(-1) | ~torch.isfinite(qvel).all(-1)
    return failed | (qvel.abs().amax(-1) > max_qvel)


def fell(height: torch.Tensor, ep: EpisodeConfig) -> torch.Tensor:
    """(W,) the object fell off the table: fall_height below its rest."""
    return height < -ep.fall_height


def pushed(obj_pos: torch.Tensor, obj_start: torch.Tensor, ep: EpisodeConfig) -> torch.Tensor:
    """(W,) the object was pushed more than max_object_xy across the table from where it started."""
    return (obj_pos[:, :2] - obj_start[:, :2]).norm(dim=-1) > ep.max_object_xy


def untouched(steps: torch.Tensor, grasp_steps: int, touching: torch.Tensor) -> torch.Tensor:
    """(W,) the grasp phase ended (`steps` done, this one included) with no touching link on the object."""
    return (steps == grasp_steps) & (touching == 0)


def dropped(
    steps: torch.Tensor, lift_done: int, height: torch.Tensor, contacts: torch.Tensor, ep: EpisodeConfig
) -> torch.Tensor:
    """(W,) the lift is done and the object is back below success_height with no contact."""
    return (steps >= lift_done) & (height < ep.success_height) & (contacts == 0)


def timed_out(steps: torch.Tensor, max_episode_length: int) -> torch.Tensor:
    """(W,) the episode ran its full length."""
    return steps >= max_episode_length


# ----------------------------------------------------------------------------- the running episodes


class EpisodeTracker:
    """Per-world sums of the running episodes; the measurements of the episode each world ended last.

    `last_episode[name]` (W,) holds MEASUREMENTS of the last ended episode of each world, `type_sums`
    (1 + len(TYPE_KEYS), K) the count and TYPE_KEYS sums by grasp type of the episodes that ended in
    the latest step, `n_failed` the worlds whose physics failed so far. An episode that began part way
    (`start_partway`) is measured but left out of the sums: training starts, and every resume restarts,
    with random episode lengths, and those first episodes had only part of their grasp phase or none.
    """

    def __init__(self, num_envs: int, num_types: int, ep: EpisodeConfig, tau_eval: float, device):
        self.ep, self.tau_eval = ep, tau_eval
        z = lambda: torch.zeros(num_envs, device=device)  # noqa: E731
        self.hold = z()  # seconds the object has been lifted, without a break
        self.success = torch.zeros(num_envs, dtype=torch.bool, device=device)
        self.intended, self.contacts = z(), z()  # object contacts over the holding steps
        self.mje, self.hold_steps = z(), z()
        self.lift = z()
        self.alpha_mimic, self.r_o = z(), z()
        self.squeeze = z()
        self.last_episode = {m.name: z() for m in MEASUREMENTS}
        self.type_sums = torch.zeros(1 + len(TYPE_KEYS), num_types, device=device)
        self.n_failed = torch.zeros((), dtype=torch.long, device=device)
        self.whole = torch.ones(num_envs, dtype=torch.bool, device=device)  # the episode began at step 0

    def update(self, height, failed, c, b, q, q_ref, terms: dict[str, torch.Tensor]) -> None:
        """Add one step: object height above rest, failed worlds, contacts c and template b (W, L),
        joints q and q_ref (W, D), and the reward terms."""
        up = lifted(height, failed, self.ep)
        self.hold.copy_(torch.where(up, self.hold + self.ep.control_dt, torch.zeros_like(self.hold)))
        self.success |= succeeded(self.hold, self.ep)
        hf = up.float()
        self.intended += hf * intended_contacts(c, b)
        self.contacts += hf * c.sum(-1)
        self.mje += hf * mje(q, q_ref, self.tau_eval)
        self.hold_steps += hf
        self.lift.copy_(torch.maximum(self.lift, torch.where(failed, 0.0, height)))
        self.alpha_mimic += terms["alpha_mimic"]
        self.r_o += terms["r_o"]

    def grip(self, at: torch.Tensor, squeeze: torch.Tensor) -> None:
        """Record the engaged links' opposing force (W,) in the worlds `at` the grasp phase's last step."""
        self.squeeze.copy_(torch.where(at, squeeze, self.squeeze))

    def measure(self, length: torch.Tensor, failed: torch.Tensor) -> dict[str, torch.Tensor]:
        """(W,) MEASUREMENTS of every world's episode so far; `length` its steps, `failed` this step's."""
        steps = length.float().clamp_min(1.0)
        return {
            "success": self.success.float(),
            "precision": contact_precision(self.intended, self.contacts),
            "mje": mean_mje(self.mje, self.hold_steps),
            "lift_height": self.lift,
            "length": length.float(),
            "failed": failed.float(),
            "alpha_mimic": self.alpha_mimic / steps,
            "r_o": self.r_o / steps,
            "squeeze": self.squeeze,
        }

    def end(self, done, failed, length, tax) -> None:
        """Record the episodes that end (`done`) into last_episode and type_sums (`tax`: their types)."""
        values = self.measure(length, failed)
        for k, v in values.items():
            self.last_episode[k].copy_(torch.where(done, v, self.last_episode[k]))
        per_episode = torch.stack([torch.ones_like(values["success"])] + [values[k] for k in TYPE_KEYS])
        self.type_sums.zero_().index_add_(1, tax, per_episode * self.counted(done).float())
        self.n_failed += failed.sum()

    def sums(self, done: torch.Tensor, two_three: torch.Tensor) -> dict[str, torch.Tensor]:
        """Sums and counts of the TRAINED measurements over the episodes that ended this step (the
        trainer averages them); success also over the 2-3 finger group's (`two_three`: (W,) bool);
        `counted` (W,) marks the episodes summed (ended, and begun at step 0)."""
        counted = self.counted(done)
        d = counted.float()
        last = self.last_episode
        out = {"count": d.sum(), "counted": counted}
        for m in TRAINED:
            v = last[m.name]
            if m.mean == "defined":
                ok = d * torch.isfinite(v).float()
                out[m.name] = torch.nan_to_num(v * ok).sum()
                out[m.count] = ok.sum()
            else:
                out[m.name] = (v * d).sum()
        small = two_three.float()
        out["success_2_3"] = (last["success"] * d * small).sum()
        out["count_2_3"] = (d * small).sum()
        out["per_type"] = self.type_sums
        return out

    def reset(self, mask: torch.Tensor) -> None:
        """Start the sums of new episodes in the masked worlds."""
        for v in (self.hold, self.intended, self.contacts, self.mje, self.hold_steps, self.lift,
                  self.alpha_mimic, self.r_o, self.squeeze):  # fmt: skip
            v.masked_fill_(mask, 0.0)
        self.success.masked_fill_(mask, False)
        self.whole |= mask

    def counted(self, done: torch.Tensor) -> torch.Tensor:
        """(W,) the episodes that end (`done`) and enter the sums: those begun at step 0."""
        return done & self.whole

    def start_partway(self, mask: torch.Tensor) -> None:
        """The masked worlds' running episodes did not begin at step 0: keep them out of the sums."""
        self.whole &= ~mask
