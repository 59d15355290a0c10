"""rsl-rl's MLPModel with its normalized inputs clipped.

Contact indicators and forces of links a grasp rarely uses have a running std near zero, so
rsl-rl's EmpiricalNormalization ((x - mean) / (std + 0.01)) turns their first contacts into
inputs of 50-100: the policy's output jumps, PPO's KL explodes and the adaptive schedule pins the
learning rate at its floor. Measured with the normalizer of a 50-iteration CPU run (4 grasp
types, 2 objects): 30% of random-action observations had a normalized input above 5, 2.5% above
20 (largest 145, all contact and force entries). Clipping the normalized inputs to +-obs_clip (as
IsaacLab and rl_games do) bounds that. The state dict is MLPModel's, so plain rsl-rl loads it.
"""

from __future__ import annotations

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalNormalization


class ClippedNormalization(EmpiricalNormalization):
    """EmpiricalNormalization whose output is clipped to [-clip, clip]."""

    def __init__(self, shape, clip: float = 5.0, eps: float = 1e-2):
        super().__init__(shape, eps=eps)
        self.clip = clip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(x).clamp(-self.clip, self.clip)


class ClippedMLPModel(MLPModel):
    """MLPModel (rsl-rl 5.x) with `obs_clip` on the normalized observations (0: no clipping)."""

    def __init__(self, obs, obs_groups, obs_set, output_dim, obs_clip: float = 5.0, **kwargs):
        super().__init__(obs, obs_groups, obs_set, output_dim, **kwargs)
        if self.obs_normalization and obs_clip > 0:
            self.obs_normalizer = ClippedNormalization(self.obs_dim, clip=obs_clip)
