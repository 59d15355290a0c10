"""Export of the student for a robot: ONNX (checked with onnxruntime) and its observation/action spec.

The ONNX graph takes what a robot measures, not grit's flat observation: the partial point cloud
and the link pads in the wrist frame, pad heights, proprioception, the grasp command and the
history window; it computes the cloud features (grit_cli.task.student.cloud_features) and runs the
network with its normalizers inside, so a robot stack needs neither grit nor torch. Outputs: the
actions (the Gaussian's mean, clipped to [-1, 1] as the environment clips them) and the
reconstructed contacts.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from grit_cli.artifacts import STUDENT_ONNX, STUDENT_SPEC_SCHEMA, atomic_path, sha256_file
from grit_cli.config import to_dict
from grit_cli.rl.student_model import StudentModel
from grit_cli.task.student import StudentLayout, cloud_features

INPUTS = ("points", "points_valid", "pads", "pad_height", "proprio", "command", "history")
OUTPUTS = ("actions", "contacts")
OPSET = 18


class StudentExport(nn.Module):
    """Robot inputs -> (actions, contacts): the cloud features, then the student network."""

    def __init__(self, model: StudentModel, basis: torch.Tensor | None, palm: int):
        super().__init__()
        self.model = model.inference_copy().cpu().eval()
        self.register_buffer("basis", basis.detach().cpu().clone() if basis is not None else None)
        self.palm = palm

    def forward(self, points, points_valid, pads, pad_height, proprio, command, history):
        feats = cloud_features(points, points_valid, pads, pad_height, self.basis, self.palm)
        x = torch.cat((feats, proprio, command, history.flatten(1)), dim=-1)
        actions, contacts = self.model.act_and_reconstruct(x)
        return actions.clamp(-1.0, 1.0), contacts


def example_inputs(layout: StudentLayout, batch: int = 1) -> dict[str, torch.Tensor]:
    """Zero inputs of the right shapes (the points valid)."""
    L, D, n = layout.L, layout.D, layout.points
    return {
        "points": torch.zeros(batch, n, 3), "points_valid": torch.ones(batch, 1),
        "pads": torch.zeros(batch, L, 3), "pad_height": torch.zeros(batch, L),
        "proprio": torch.zeros(batch, 2 * D + 6), "command": torch.zeros(batch, D + L + 7),
        "history": torch.zeros(batch, layout.history, layout.frame),
    }  # fmt: skip


def export_onnx(module: StudentExport, layout: StudentLayout, path: str | Path) -> Path:
    """Write the ONNX file atomically; the batch dimension is dynamic."""
    args = tuple(example_inputs(layout, 2)[k] for k in INPUTS)
    axes = {k: {0: "batch"} for k in (*INPUTS, *OUTPUTS)}
    # TorchScript exporter: one self-contained file, no onnxscript, a second here (torch.export's: 5 s);
    # every export is checked with onnxruntime. It warns about every LSTM (the graph's states are
    # explicit zeros of the batch's size) and about its deprecation.
    with atomic_path(path) as tmp, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Exporting a model to ONNX with a batch_size other than 1")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        torch.onnx.export(module, args, str(tmp), input_names=list(INPUTS), output_names=list(OUTPUTS),
                          dynamic_axes=axes, opset_version=OPSET, dynamo=False)  # fmt: skip
    return Path(path)


def run_onnx(path: str | Path, inputs: dict[str, torch.Tensor]) -> dict[str, np.ndarray]:
    """Outputs of the ONNX file under onnxruntime (CPU) for torch inputs."""
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feed = {k: inputs[k].detach().cpu().numpy().astype(np.float32) for k in INPUTS}
    return dict(zip(OUTPUTS, sess.run(list(OUTPUTS), feed), strict=True))


def check_onnx(path: str | Path, module: StudentExport, inputs: dict[str, torch.Tensor]) -> dict[str, float]:
    """Largest absolute differences between onnxruntime and torch on `inputs` (B rows), per output."""
    with torch.no_grad():
        ref = module(*(inputs[k].detach().cpu() for k in INPUTS))
    got = run_onnx(path, inputs)
    return {k: float(np.abs(got[k] - r.numpy()).max()) for k, r in zip(OUTPUTS, ref, strict=True)}


def _vec(x: torch.Tensor) -> list[float]:
    return [round(float(v), 7) for v in x.detach().cpu().reshape(-1)]


def _part(name: str, size: int, unit: str, **more: Any) -> dict[str, Any]:
    return {"name": name, "size": size, "unit": unit, **more}


def spec(env, layout: StudentLayout, model: StudentModel, obs_cfg: Any, basis: torch.Tensor | None,
         onnx_path: Path, extra: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """The observation / action specification a robot stack needs to run student.onnx without grit."""
    hand, cfg = env.hand, env.cfg
    L, D, A, k, n = layout.L, layout.D, layout.num_actions, layout.history, layout.points
    links, joints = list(hand.link_keys), list(hand.actuators)
    ac, ep = cfg.action, cfg.episode
    wrist = "wrist"
    frame = [
        _part("q", D, "rad (actuator space)", order=joints),
        _part("q_target_prev_minus_q", D, "rad", description="the previous action's joint target minus q"),
        _part("action_prev", A, "[-1, 1]", description="the previous output `actions` (zeros at the start)"),
    ]
    inputs = [
        {"name": "points", "shape": ["batch", n, 3], "unit": "m", "frame": wrist,
         "description": "single-view partial point cloud of the object (its segmented depth pixels), "
                        f"resampled to {n} points, repeating points when fewer are visible; zeros if none"},
        {"name": "points_valid", "shape": ["batch", 1], "unit": "0 | 1",
         "description": "1 when `points` holds object points, else 0"},
        {"name": "pads", "shape": ["batch", L, 3], "unit": "m", "frame": wrist, "order": links,
         "description": "fingerpad centres of the L links (forward kinematics)"},
        {"name": "pad_height", "shape": ["batch", L], "unit": "m", "order": links,
         "frame": "world: height above the table top"},
        {"name": "proprio", "shape": ["batch", 2 * D + 6], "components": [
            _part("q", D, "rad", order=joints), _part("q_target_prev_minus_q", D, "rad"),
            _part("v_w", 3, "m/s", frame=wrist, description="wrist linear velocity"),
            _part("w_w", 3, "rad/s", frame=wrist, description="wrist angular velocity")]},
        {"name": "command", "shape": ["batch", D + L + 7], "description": "grasp command o_g", "components": [
            _part("q_ref_minus_q", D, "rad", description="the template's joint configuration minus q"),
            _part("b", L, "0 | 1", order=links, description="links the template engages"),
            _part("wrist_target_rel", 4, "quaternion", description="conj(w) * w_target: the rotation "
                  "from the current to the target wrist orientation, sign chosen so that its w >= 0"),
            _part("d_trgt", 3, "unit vector", frame=wrist, description="approach direction")]},
        {"name": "history", "shape": ["batch", k, layout.frame], "frame_components": frame,
         "order": "oldest first; the last row is the current step",
         "reset": "at the episode start every row is the current frame"},
    ]  # fmt: skip
    outputs = [
        {"name": "actions", "shape": ["batch", A], "range": [-1.0, 1.0], "components": [
            _part("wrist_position_delta", 3, "[-1, 1]", frame=wrist, scale_m=ac.wrist_pos_scale,
                  rule="wrist position target = p_w + R_w (scale_m * a[0:3])"),
            _part("wrist_rotation_delta", 4, "[-1, 1]", scale=ac.wrist_rot_scale,
                  rule="dq = normalize((1, 0, 0, 0) + scale * a[3:7]); wrist orientation target = w * dq"),
            _part("joint_delta", D, "[-1, 1]", order=joints, scale_rad=ac.joint_scale,
                  rule=_joint_rule(ac))]},
        {"name": "contacts", "shape": ["batch", 2 * L], "components": [
            _part("c_hat", L, "0 | 1", order=links, description="reconstructed contacts (> 0.5: contact)"),
            _part("f_hat", L, f"log1p(f / {cfg.obs.force_scale}), f in N", order=links,
                  description="reconstructed contact force magnitudes")]},
    ]  # fmt: skip
    norm = {
        "where": "inside the ONNX graph: feed raw values in the units above",
        "static_layout": [{"name": b, "size": s} for b, s in layout.blocks if b != "history"],
    }
    for key, module in (("static", model.obs_normalizer), ("history", model.history_normalizer)):
        if hasattr(module, "mean"):
            norm[f"{key}_mean"], norm[f"{key}_std"] = _vec(module.mean), _vec(module.std)
    features = {
        "where": "inside the ONNX graph, from points and pads",
        "x_rel": "mean(points) - pads[palm_link]",
        "d_hand": "nearest point of `points` - pad, per link",
        "bps": "distance from pads[palm_link] + bps_basis_m[j] to the nearest point of `points`",
        "bps_basis_m": basis.cpu().numpy().round(6).tolist() if basis is not None else None,
    }
    episode = {
        "grasp_s": ep.grasp_time, "lift_s": ep.lift_time, "hold_s": ep.hold_time, "lift_m": ep.lift_height,
        "note": "in training the wrist target rises lift_m over lift_s after grasp_s, on top of the actions",
    }  # fmt: skip
    return {
        "schema": STUDENT_SPEC_SCHEMA, "format": "onnx", "file": STUDENT_ONNX, "opset": OPSET,
        "sha256": sha256_file(onnx_path), "hand": hand.name, "control_dt_s": ep.control_dt,
        "frames": {"world": "z up, table top at z = 0 (m)",
                   "wrist": "the hand frame (site 'wrist'): +z out of the palm (the approach direction), "
                            "+x from the wrist towards the fingertips, +y = z x x",
                   "quaternion": "w, x, y, z (MuJoCo's order), unit norm"},
        "joints": joints, "joint_limits_rad": env.q_limits.cpu().numpy().round(6).tolist(), "links": links,
        "palm_link": int(env.palm_link), "inputs": inputs, "outputs": outputs, "normalization": norm,
        "features": features, "episode": episode, "camera": to_dict(obs_cfg.camera), **extra,
    }  # fmt: skip


def export_student(model: StudentModel, observation, env, onnx_path: Path, spec_path: Path) -> dict[str, Any]:
    """Write student.onnx and student_spec.json; check them on the env's latest observations.

    Two checks, on up to 64 worlds: onnxruntime against torch on the robot inputs, and those
    inputs through the graph's features against the student on the env's own "student" group.
    """
    from grit_cli.artifacts import write_json_atomic

    module = StudentExport(model, observation.basis, env.palm_link)
    export_onnx(module, observation.layout, onnx_path)
    raw = {k: v[: min(64, env.num_envs)].cpu() for k, v in observation.raw.items()}
    err = check_onnx(onnx_path, module, raw)
    with torch.no_grad():
        flat = env.get_observations()["student"][: len(raw["points"])]
        direct, _ = model.act_and_reconstruct(flat.to(next(model.parameters()).device))
        via, _ = module(*(raw[k] for k in INPUTS))
    err["actions_vs_env_obs"] = float((direct.clamp(-1.0, 1.0).cpu() - via).abs().max())
    check = {"rows": len(raw["points"]), "max_abs_error": err}
    doc = spec(env, observation.layout, model, observation.cfg, observation.basis, onnx_path,
               {"check": check})  # fmt: skip
    write_json_atomic(spec_path, doc)
    return check


def _joint_rule(ac) -> str:
    if ac.joint_mode == "current":
        return "q_target = clip(q + scale_rad * a[7:], joint_limits_rad)"
    if ac.joint_mode == "template":
        return f"q_target = clip(q_ref + {ac.joint_residual} * a[7:], joint_limits_rad)"
    lead = ac.joint_lead
    return f"q_target = q_target_prev + scale_rad * a[7:], clipped to [q - {lead}, q + {lead}] and the limits"
