"""The distillation curriculum as one rsl-rl algorithm: DAgger behaviour cloning, then PPO.

Phase "bc" (iterations 0 .. bc_iterations-1), DAgger (Ross et al. 2011): the rollouts run the
student (each step's action is the teacher's with probability beta, falling to 0), and every
visited state is labelled with the teacher's action. The update minimizes

    L_bc = c_a MSE(mu_student(o), clip(a_teacher(o_priv))) + c_r MSE((c, f)_hat, (c, f)) + c_v L_value

over shuffled mini-batches of the rollout; the value term trains the asymmetric critic (privileged
"critic" group) on the student's returns, so PPO starts with a critic of the right policy.

Phase "rl": rsl-rl's PPO update, unchanged (actor = the student on its own observations, critic on
the privileged ones), then one auxiliary epoch of c_r MSE(recon) + (1 - rho) c_a' MSE(action):
RDG's loss rho PPO + MSE(recon) + 0.1 (1 - rho) MSE(action), taken as a second step after PPO's
instead of one summed loss, so that PPO's update stays rsl-rl's own.

Why not rsl-rl's Distillation and RNNModel: Distillation has no reconstruction or value loss, steps
through the rollout one time step at a time for recurrent students, and keeps a storage without
returns, so PPO could not take over from it in the same run; RNNModel carries its hidden state
through the whole episode, where the paper's encoder reads exactly the last k steps.
"""

from __future__ import annotations

import torch
from rsl_rl.algorithms import PPO
from rsl_rl.models import MLPModel
from torch import nn

from grit_cli.rl.student_model import StudentModel

# loss_dict keys that are not losses: the runner files them under distill/ instead of loss/
DISTILL_KEYS = ("phase", "rho", "teacher_mix", "action_mse", "contact_accuracy", "contact_precision",
                "contact_recall", "contact_f1", "force_mae")  # fmt: skip


class ContactStats:
    """Confusion counts of the reconstructed contact flags and the force error, over many batches."""

    def __init__(self, L: int, force_scale: float):
        self.L, self.force_scale = L, force_scale
        self.sums = torch.zeros(6)  # tp, fp, fn, tn, |f err| over true contacts, true contacts

    @torch.no_grad()
    def add(self, recon: torch.Tensor, target: torch.Tensor) -> None:
        L = self.L
        c_hat, c = recon[..., :L] > 0.5, target[..., :L] > 0.5
        # forces are observed as log1p(f / scale): back to newtons
        f_hat = torch.expm1(recon[..., L:].clamp(min=0.0)) * self.force_scale
        f = torch.expm1(target[..., L:]) * self.force_scale
        s = torch.stack([(c_hat & c).sum(), (c_hat & ~c).sum(), (~c_hat & c).sum(), (~c_hat & ~c).sum(),
                         ((f_hat - f).abs() * c).sum(), c.sum()]).float()  # fmt: skip
        self.sums += s.cpu()

    def summary(self) -> dict[str, float]:
        tp, fp, fn, tn, ferr, nc = self.sums.tolist()
        n = tp + fp + fn + tn
        nan = float("nan")
        prec = tp / (tp + fp) if tp + fp else nan
        rec = tp / (tp + fn) if tp + fn else nan
        return {
            "contact_accuracy": (tp + tn) / n if n else nan,
            "contact_precision": prec,
            "contact_recall": rec,
            "contact_f1": 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else nan,
            "force_mae": ferr / nc if nc else nan,
        }


class StudentPPO(PPO):
    """rsl-rl PPO on the student actor, with a DAgger phase first and auxiliary losses after it."""

    actor: StudentModel

    def __init__(
        self,
        actor: StudentModel,
        critic: MLPModel,
        storage,
        bc_iterations: int = 0,
        bc_learning_rate: float = 5e-4,
        bc_num_learning_epochs: int = 2,
        bc_num_mini_batches: int = 4,
        bc_action_coef: float = 1.0,
        bc_recon_coef: float = 1.0,
        bc_value_coef: float = 0.5,
        bc_teacher_mix: float = 0.5,
        bc_max_grad_norm: float = 1.0,
        rl_action_coef: float = 0.1,
        rl_recon_coef: float = 1.0,
        rl_rho_iterations: int = 200,
        rl_aux_mini_batches: int = 4,
        force_scale: float = 5.0,
        **ppo_kwargs,
    ) -> None:
        super().__init__(actor, critic, storage, **ppo_kwargs)
        self.bc_iterations = bc_iterations
        self.bc = {"lr": bc_learning_rate, "epochs": bc_num_learning_epochs,
                   "mini_batches": bc_num_mini_batches, "action": bc_action_coef, "recon": bc_recon_coef,
                   "value": bc_value_coef, "mix": bc_teacher_mix,
                   "max_grad_norm": bc_max_grad_norm}  # fmt: skip
        self.rl = {"action": rl_action_coef, "recon": rl_recon_coef,
                   "rho_iterations": max(rl_rho_iterations, 1),
                   "mini_batches": rl_aux_mini_batches}  # fmt: skip
        self.force_scale = force_scale
        self.ppo_learning_rate = self.learning_rate
        self.teacher: MLPModel | None = None
        self.iteration = 0  # index of the iteration being collected; the runner sets it on resume
        self.gen = torch.Generator(device=self.device).manual_seed(0)
        self.set_iteration(0)

    # ------------------------------------------------------------------ curriculum

    @property
    def phase(self) -> str:
        return "bc" if self.iteration < self.bc_iterations else "rl"

    @property
    def rho(self) -> float:
        """PPO's share: 0 in DAgger, then rising linearly to 1."""
        if self.phase == "bc":
            return 0.0
        return min((self.iteration - self.bc_iterations + 1) / self.rl["rho_iterations"], 1.0)

    @property
    def teacher_mix(self) -> float:
        if self.phase != "bc":
            return 0.0
        return self.bc["mix"] * (1.0 - self.iteration / max(self.bc_iterations - 1, 1))

    def set_iteration(self, it: int) -> None:
        """Continue at iteration `it` (a resume): the learning rate of that iteration's phase."""
        self.iteration = it
        if self.phase == "bc":
            self._set_lr(self.bc["lr"])

    def _set_lr(self, lr: float) -> None:
        self.learning_rate = lr
        for g in self.optimizer.param_groups:
            g["lr"] = lr

    def attach_teacher(self, teacher: MLPModel) -> None:
        """The frozen teacher actor that labels the states (reads the "policy" group)."""
        self.teacher = teacher.to(self.device).eval()
        for p in self.teacher.parameters():
            p.requires_grad_(False)

    def teacher_actions(self, obs) -> torch.Tensor:
        with torch.no_grad():
            return self.teacher(obs).clamp(-1.0, 1.0)  # what the env would execute

    # ------------------------------------------------------------------ rsl-rl hooks

    def act(self, obs):
        actions = super().act(obs)
        beta = self.teacher_mix
        if beta > 0.0:
            pick = torch.rand(actions.shape[0], 1, generator=self.gen, device=self.device) < beta
            actions = torch.where(pick, self.teacher_actions(obs), actions)
        return actions

    def update(self) -> dict[str, float]:
        out = {"phase": 0.0 if self.phase == "bc" else 1.0, "rho": self.rho, "teacher_mix": self.teacher_mix}
        if self.phase == "bc":
            keys = ("epochs", "mini_batches", "action", "recon", "value")
            out |= self._supervised(**{k: self.bc[k] for k in keys})
            self._update_normalizers()
            self.storage.clear()
        else:
            if self.iteration == self.bc_iterations:  # the first PPO iteration
                self._set_lr(self.ppo_learning_rate)
            out |= super().update()  # rsl-rl's PPO; the rollout stays in the storage until overwritten
            rl = self.rl
            out |= self._supervised(
                epochs=1,
                mini_batches=rl["mini_batches"],
                action=rl["action"] * (1.0 - self.rho),
                recon=rl["recon"],
                value=0.0,
            )
        self.iteration += 1
        return out

    # ------------------------------------------------------------------ supervised step

    def _update_normalizers(self) -> None:
        obs = self.storage.observations.flatten(0, 1)
        self.actor.update_normalization(obs)
        self.critic.update_normalization(obs)

    def _supervised(self, epochs: int, mini_batches: int, action: float, recon: float, value: float) -> dict:
        """Imitation, reconstruction (and value) losses over shuffled mini-batches of the last rollout."""
        obs = self.storage.observations.flatten(0, 1)
        returns = self.storage.returns.flatten(0, 1)
        N = obs.batch_size[0]
        size = max(N // max(mini_batches, 1), 1)
        stats = ContactStats(self.actor.recon_dim // 2, self.force_scale)
        sums = {"action_imitation": 0.0, "contact_recon": 0.0, "value": 0.0, "action_mse": 0.0}
        steps = 0
        params = list(self.actor.parameters()) + (list(self.critic.parameters()) if value else [])
        for epoch in range(epochs):
            perm = torch.randperm(N, device=self.device)
            for i in range(max(N // size, 1)):
                b = obs[perm[i * size : (i + 1) * size]]
                target_a = self.teacher_actions(b)
                mean = self.actor(b)
                rec = self.actor.last_recon
                loss_a = nn.functional.mse_loss(mean, target_a)
                loss_r = nn.functional.mse_loss(rec, b["contacts"])
                loss = action * loss_a + recon * loss_r
                if value:
                    v = self.critic(b)
                    loss_v = nn.functional.mse_loss(v, returns[perm[i * size : (i + 1) * size]])
                    loss = loss + value * loss_v
                    sums["value"] += loss_v.item()
                if epoch == 0:
                    stats.add(rec.detach(), b["contacts"])
                self.optimizer.zero_grad()
                loss.backward()
                if self.is_multi_gpu:
                    self.reduce_parameters()
                nn.utils.clip_grad_norm_(params, self.bc["max_grad_norm"])
                self.optimizer.step()
                sums["action_imitation"] += action * loss_a.item()
                sums["contact_recon"] += loss_r.item()
                sums["action_mse"] += loss_a.item()
                steps += 1
        out = {k: v / max(steps, 1) for k, v in sums.items() if k != "value" or value}
        out |= stats.summary()
        return out
