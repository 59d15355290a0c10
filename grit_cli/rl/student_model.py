"""The student network: an LSTM encoder over the last k steps that reconstructs the contacts, and the actor.

    latent = [norm(static), h_k, (c, f)_hat]      h_k: LSTM over norm(frames t-k+1 .. t)
    action = MLP(latent)  (the Gaussian's mean; rsl-rl's distribution on top, as for the teacher)

"static" is everything of the "student" group before the history window (partial point cloud
features, proprioception, o_g). The window is part of the observation, so the model is feed-forward
for rsl-rl (no hidden state to carry, PPO's shuffled mini-batches apply) and a deployed robot keeps
the k frames itself. An rsl-rl MLPModel subclass: the distribution, std, log-probs and the saving
and loading of PPO work unchanged; the contact reconstruction of the last forward is `last_recon`.
"""

from __future__ import annotations

import copy

import torch
from rsl_rl.models import MLPModel
from rsl_rl.modules import MLP, EmpiricalNormalization
from tensordict import TensorDict
from torch import nn


class StudentModel(MLPModel):
    """rsl-rl model of the student actor (obs set "actor" -> the "student" group)."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        hidden_dims: tuple[int, ...] | list[int] = (512, 256, 128),
        activation: str = "elu",
        obs_normalization: bool = True,
        distribution_cfg: dict | None = None,
        static_dim: int = 0,
        history: int = 10,
        frame_dim: int = 0,
        recon_dim: int = 0,
        rnn_hidden_dim: int = 128,
        rnn_num_layers: int = 1,
        recon_hidden_dims: tuple[int, ...] | list[int] = (128,),
    ) -> None:
        self.static_dim, self.history, self.frame_dim = static_dim, history, frame_dim
        self.recon_dim, self.rnn_hidden_dim = recon_dim, rnn_hidden_dim
        super().__init__(obs, obs_groups, obs_set, output_dim, hidden_dims, activation, obs_normalization,
                         distribution_cfg)  # fmt: skip
        if self.obs_dim != static_dim + history * frame_dim:
            raise ValueError(f"the student group has {self.obs_dim} values, the layout {static_dim} + "
                             f"{history} x {frame_dim}")  # fmt: skip
        # two normalizers: the static block, and one shared by the k frames of the window
        norm = (lambda n: EmpiricalNormalization(n)) if obs_normalization else (lambda n: nn.Identity())
        self.obs_normalizer = norm(static_dim)
        self.history_normalizer = norm(frame_dim)
        self.lstm = nn.LSTM(frame_dim, rnn_hidden_dim, rnn_num_layers, batch_first=True)
        self.contact_head = MLP(rnn_hidden_dim, recon_dim, list(recon_hidden_dims), activation)
        self.last_recon: torch.Tensor | None = None

    def _get_latent_dim(self) -> int:
        return self.static_dim + self.rnn_hidden_dim + self.recon_dim

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(latent, contact reconstruction) of flat student observations (B, obs_dim)."""
        S, k, F = self.static_dim, self.history, self.frame_dim
        static = self.obs_normalizer(x[:, :S])
        frames = self.history_normalizer(x[:, S:].reshape(-1, F)).reshape(-1, k, F)
        # explicit zero states: an exported graph then takes any batch size
        h0 = frames.new_zeros(self.lstm.num_layers, frames.shape[0], self.rnn_hidden_dim)
        out, _ = self.lstm(frames, (h0, h0))
        h = out[:, -1]
        recon = self.contact_head(h)
        return torch.cat((static, h, recon), dim=-1), recon

    def get_latent(self, obs: TensorDict, masks=None, hidden_state=None) -> torch.Tensor:
        x = torch.cat([obs[g] for g in self.obs_groups], dim=-1)
        lead = x.shape[:-1]
        latent, recon = self.encode(x.reshape(-1, x.shape[-1]))
        self.last_recon = recon.reshape(*lead, -1)
        return latent.reshape(*lead, -1)

    def update_normalization(self, obs: TensorDict) -> None:
        if self.obs_normalization:
            x = torch.cat([obs[g] for g in self.obs_groups], dim=-1).reshape(-1, self.obs_dim)
            self.obs_normalizer.update(x[:, : self.static_dim])  # type: ignore[operator]
            self.history_normalizer.update(x[:, self.static_dim :].reshape(-1, self.frame_dim))  # type: ignore

    def act_and_reconstruct(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Deterministic actions (the mean) and contact reconstruction of flat observations (B, obs_dim)."""
        latent, recon = self.encode(x)
        out = self.mlp(latent)
        if self.distribution is not None:
            out = self.distribution.deterministic_output(out)
        return out, recon

    def inference_copy(self) -> StudentModel:
        """A deep copy without the last forward's tensors (which deepcopy refuses)."""
        dist = self.distribution
        saved = self.last_recon, getattr(dist, "_distribution", None)
        self.last_recon = None
        if dist is not None:
            dist._distribution = None
        try:
            return copy.deepcopy(self)
        finally:
            self.last_recon = saved[0]
            if dist is not None:
                dist._distribution = saved[1]

    def as_jit(self) -> nn.Module:
        raise NotImplementedError("export the student with grit_cli.rl.export.export_onnx")

    def as_onnx(self, verbose: bool = False) -> nn.Module:
        raise NotImplementedError("export the student with grit_cli.rl.export.export_onnx")
