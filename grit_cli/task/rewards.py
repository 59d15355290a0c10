"""Reward terms (paper Sec. "Taxonomy-condition Control Policy") and the formulations built from them.

Each term is a pure function of the batched state; `compute` combines them as the chosen
formulation does and returns every term, logged as reward/<name>:
  grit       r = r_h * alpha_h + r_o * alpha_o - r_pen       (multiplicative composite)
  naive-sum  r = r_h + r_o - r_pen + w_mimic * alpha_mimic   (the paper's additive variant)
  rdg        RobustDexGrasp's additive reward (shared/docs/baselines.md), on our state
  graspxl    GraspXL's additive reward, the whole surface graspable
rdg and graspxl add w_mimic * alpha_mimic too when w_mimic > 0: the paper's Fig. 5 retrains the
baselines with the taxonomy's mimic term (RewardConfig.mimic_weight has the defaults).
"""

from __future__ import annotations

import dataclasses

import torch

from grit_cli.task.command import GraspCommand
from grit_cli.task.config import RewardConfig
from grit_cli.task.features import Features
from grit_cli.task.geometry import quat_apply
from grit_cli.task.state import GraspState

GRAVITY = 9.81  # m/s^2: GraspXL caps each contact force at a multiple of the object's weight


@dataclasses.dataclass
class RewardContext:
    """What the terms need besides the state: the previous action and episode facts."""

    action: torch.Tensor  # (W, A) this step's action
    prev_action: torch.Tensor  # (W, A)
    obj_start: torch.Tensor  # (W, 3) object position at reset
    obj_mass: torch.Tensor  # (W,)
    grasp_phase: torch.Tensor  # (W,) bool: before the lift starts
    is_tip: torch.Tensor  # (L,) bool: the last link of each digit
    is_thumb: torch.Tensor  # (L,) bool
    is_palm: torch.Tensor  # (L,) bool
    control_dt: float


# ----------------------------------------------------------------------------- GRIT terms


def grasp_centre_offset(s: GraspState, ft: Features, cmd: GraspCommand) -> torch.Tensor:
    """(W, 3) object centre minus the template's grasp centre (the mean engaged pad at q_ref), world."""
    return ft.palm_pos + ft.x_rel - (s.wrist_pos + quat_apply(s.wrist_quat, cmd.c_ref))


def hand_offset(s: GraspState, ft: Features, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """(W, 3) object centre minus r_h's hand point: x_rel (the palm pad), or the template's grasp centre."""
    return ft.x_rel if cfg.hand_centre == "palm" else grasp_centre_offset(s, ft, cmd)


def r_h(s: GraspState, ft: Features, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """Reward approaching: hand-centre proximity plus engaged links' proximity to the surface."""
    L_plus = cmd.b.sum(-1).clamp_min(1.0)
    links = (cmd.b * torch.exp(-cfg.gamma_l * ft.d_link)).sum(-1) / L_plus
    return torch.exp(-cfg.gamma_r * hand_offset(s, ft, cmd, cfg).norm(dim=-1)) + links


def alpha_dir(ft: Features, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """Attenuate when the wrist's approach direction d_w leaves the target direction d_trgt."""
    return torch.exp(-cfg.gamma_dir * (ft.d_w - cmd.d_trgt).norm(dim=-1))


def alpha_vel(s: GraspState, cfg: RewardConfig) -> torch.Tensor:
    """Attenuate fast wrist motion."""
    return torch.exp(-cfg.gamma_v * (s.v_w.square().sum(-1) + cfg.eta * s.w_w.square().sum(-1)))


def alpha_act(ctx: RewardContext, cfg: RewardConfig) -> torch.Tensor:
    """Attenuate abrupt action changes."""
    return torch.exp(-cfg.gamma_a * (ctx.action - ctx.prev_action).square().sum(-1))


def force_term(f: torch.Tensor, cfg: RewardConfig) -> torch.Tensor:
    return (f / cfg.force_ref).clamp(max=1.0)


def opposing_force(s: GraspState) -> torch.Tensor:
    """(W, L) the part of each link's force on the object that the rest of the hand opposes.

    min(max(0, -F_l . R_l / |R_l|), |R_l|) with R_l the sum of the other links' forces: pads that
    squeeze the object between them keep the force they balance, pads that all press it the same way
    (into the table) keep none, a link touching alone has nothing to push against, and a hard push
    against a light touch counts only as much as the touch pushes back."""
    F = s.f[..., None] * s.n
    rest = F.sum(1, keepdim=True) - F
    back = rest.norm(dim=-1)
    along = -(F * rest).sum(-1) / back.clamp_min(1e-6)
    return torch.minimum(along.clamp_min(0.0), back)


def r_o(s: GraspState, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """Reward engaged links touching the object along their template normals, with force."""
    opp = opposing_force(s) if "opposing" in (cfg.r_o_force, cfg.r_o_contact) else None
    c = s.c if cfg.r_o_contact == "touch" else opp / s.f.clamp_min(1e-6) * s.c
    align = (s.to_wrist(s.n) * cmd.n_ref).sum(-1) * c
    f = s.f if cfg.r_o_force == "magnitude" else opp
    per_link = cfg.lambda_d * align + cfg.lambda_c * c + cfg.lambda_i * force_term(f, cfg)
    total = (cmd.b * per_link).sum(-1)
    return total if cfg.r_o_norm == "sum" else total / cmd.b.sum(-1).clamp_min(1.0)


def alpha_obj(s: GraspState, ctx: RewardContext, cfg: RewardConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """(alpha_vel, alpha_xy) of the object: attenuate fast object motion and lateral displacement.

    x_obj^xy is read in the grasp frame as the task sets it up: origin at the object's start, z up
    (the lift direction), so sliding or pushing the object counts and lifting it does not."""
    vel = torch.exp(-cfg.gamma_ov * (s.v_o.square().sum(-1) + cfg.eta_o * s.w_o.square().sum(-1)))
    xy = torch.exp(-cfg.gamma_xy * (s.obj_pos[:, :2] - ctx.obj_start[:, :2]).norm(dim=-1))
    return vel, xy


def mimic_loss(q: torch.Tensor, cmd: GraspCommand, tau_act: float, tau_rest: float) -> torch.Tensor:
    """L_mimic: squared excess of |q - q_ref| over the margins, averaged over active and resting joints."""
    err = (q - cmd.q_ref).abs()
    act = cmd.joint_active.float()
    rest = 1.0 - act
    e_act = ((err - tau_act).clamp_min(0.0).square() * act).sum(-1) / act.sum(-1).clamp_min(1.0)
    e_rest = ((err - tau_rest).clamp_min(0.0).square() * rest).sum(-1) / rest.sum(-1).clamp_min(1.0)
    return e_act + e_rest


def alpha_mimic(s: GraspState, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """Attenuate departures from the template's joint configuration beyond the margins."""
    return torch.exp(-cfg.gamma_m * mimic_loss(s.q, cmd, cfg.tau_act, cfg.tau_rest))


def r_pen(s: GraspState, cmd: GraspCommand, cfg: RewardConfig) -> torch.Tensor:
    """Penalize hand-table contacts and object contacts on links the template leaves out."""
    unintended = cfg.lambda_un_c * s.c_un + cfg.lambda_un_i * force_term(s.f_un, cfg)
    off_template = cfg.lambda_off * (1.0 - cmd.b) * (cfg.lambda_c * s.c + cfg.lambda_i * force_term(s.f, cfg))
    return (unintended + off_template).sum(-1)


def mje(q: torch.Tensor, q_ref: torch.Tensor, tau_eval: float) -> torch.Tensor:
    """The paper's mean joint error: mean over joints of max(|q - q_ref| - tau_eval, 0)^2."""
    return ((q - q_ref).abs() - tau_eval).clamp_min(0.0).square().mean(-1)


# ----------------------------------------------------------------------------- baselines


def rdg_reward(s: GraspState, ft: Features, ctx: RewardContext, cfg: RewardConfig) -> dict[str, torch.Tensor]:
    """RobustDexGrasp's additive reward (coefficients: cfg.rdg; impulses are force x control period)."""
    c = cfg.rdg
    tip_dis = torch.where(ctx.is_thumb, c.distance_thumb_tip, c.distance_tip)
    w_dis = torch.where(ctx.is_tip, tip_dis, c.distance_link)
    tip_con = torch.where(ctx.is_thumb, c.contact_thumb_tip, c.contact_tip)
    w_con = torch.where(ctx.is_palm, c.contact_palm, torch.where(ctx.is_tip, tip_con, c.contact_link))
    imp = s.f * ctx.control_dt
    imp_un = s.f_un * ctx.control_dt
    r_dis = -c.distance * (w_dis * ft.d_link).sum(-1)
    r_contact = c.contact * (w_con * s.c).sum(-1) + c.impulse * imp.clamp(max=c.impulse_clip).sum(-1)
    heights = torch.log(c.height_scale * ft.d_table.clamp(c.height_min, c.height_max))
    r_height = c.height * heights.sum(-1) - c.table_contact * s.c_un.sum(-1)
    r_height = r_height - c.table_impulse * imp_un.sum(-1)
    v_w = s.v_w.norm(dim=-1)
    wrist = -c.wrist_speed * torch.where(v_w > c.wrist_fast, c.wrist_fast_factor * v_w, v_w)
    wrist = wrist - c.wrist_angular_speed * s.w_w.norm(dim=-1)
    # object motion is penalized while grasping; in the lift the object is meant to move
    g = ctx.grasp_phase.float()
    obj = g * (
        -c.object_speed * s.v_o.norm(dim=-1)
        - c.object_angular_speed * s.w_o.norm(dim=-1)
        - c.object_displacement * (s.obj_pos - ctx.obj_start).norm(dim=-1)
    )
    r_reg = wrist + obj
    return {"r_dis": r_dis, "r_contact": r_contact, "r_height": r_height, "r_reg": r_reg,
            "total": r_dis + r_contact + r_height + r_reg}  # fmt: skip


def graspxl_reward(
    s: GraspState, ft: Features, cmd: GraspCommand, ctx: RewardContext, cfg: RewardConfig
) -> dict[str, torch.Tensor]:
    """GraspXL's additive reward with the whole object surface graspable (coefficients: cfg.graspxl)."""
    c = cfg.graspxl
    r_goal = -c.direction * (ft.d_w - cmd.d_trgt).norm(dim=-1) - c.centre * ft.x_rel.norm(dim=-1)
    cap = c.impulse_cap * ctx.obj_mass * GRAVITY
    imp = torch.minimum(s.f, cap[:, None]) * ctx.control_dt
    closeness = torch.exp(-c.closeness_sharpness * ft.d_link).sum(-1)
    contact = c.contact * s.c.sum(-1) + c.impulse * imp.sum(-1) + c.closeness * closeness
    vel = -c.wrist_speed * s.v_w.square().sum(-1) - c.wrist_angular_speed * s.w_w.square().sum(-1)
    vel = vel - c.object_speed * s.v_o.square().sum(-1) - c.object_angular_speed * s.w_o.square().sum(-1)
    r_grasp = contact + vel.clamp(min=-c.velocity_floor)
    return {"r_goal": r_goal, "r_grasp": r_grasp, "total": r_goal + r_grasp}


# ----------------------------------------------------------------------------- formulations


def compute(
    s: GraspState, ft: Features, cmd: GraspCommand, ctx: RewardContext, cfg: RewardConfig
) -> dict[str, torch.Tensor]:
    """Every term of the GRIT reward plus the chosen formulation's total (key 'total')."""
    a_dir, a_vel, a_act = alpha_dir(ft, cmd, cfg), alpha_vel(s, cfg), alpha_act(ctx, cfg)
    o_vel, o_xy = alpha_obj(s, ctx, cfg)
    a_mimic = alpha_mimic(s, cmd, cfg)
    terms = {
        "r_h": r_h(s, ft, cmd, cfg),
        "alpha_dir": a_dir,
        "alpha_vel": a_vel,
        "alpha_act": a_act,
        "alpha_h": a_dir * a_vel * a_act,
        "r_o": r_o(s, cmd, cfg),
        "alpha_obj_vel": o_vel,
        "alpha_xy": o_xy,
        "alpha_obj": o_vel * o_xy,
        "alpha_mimic": a_mimic,
        "alpha_o": o_vel * o_xy * a_mimic,
        "r_pen": r_pen(s, cmd, cfg),
    }
    if cfg.formulation == "grit":
        terms["total"] = terms["r_h"] * terms["alpha_h"] + terms["r_o"] * terms["alpha_o"] - terms["r_pen"]
    elif cfg.formulation == "naive-sum":
        terms["total"] = terms["r_h"] + terms["r_o"] - terms["r_pen"] + cfg.mimic_weight * a_mimic
    elif cfg.formulation in ("rdg", "graspxl"):
        parts = (
            rdg_reward(s, ft, ctx, cfg) if cfg.formulation == "rdg" else graspxl_reward(s, ft, cmd, ctx, cfg)
        )
        terms.update({f"{cfg.formulation}/{k}": v for k, v in parts.items() if k != "total"})
        terms["total"] = parts["total"] + cfg.mimic_weight * a_mimic
    else:
        raise ValueError(f"unknown reward formulation {cfg.formulation!r}")
    return terms
