"""Configuration of the grasping task: timing, actions, resets, observations and reward coefficients.

Symbols follow the paper (Sec. "Taxonomy-condition Control Policy"); defaults are ours, the paper
gives none. Every coefficient is a config key, e.g. `--set reward.gamma_m=5`.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, get_args

from grit_cli.config import at_least, positive, signed
from grit_cli.sim.config import PhysicsConfig

RewardName = Literal["grit", "naive-sum", "rdg", "graspxl"]
REWARDS: tuple[str, ...] = get_args(RewardName)
ObservationName = Literal["grit", "rdg", "graspxl"]
OBSERVATIONS: tuple[str, ...] = get_args(ObservationName)


@dataclasses.dataclass(frozen=True)
class EpisodeConfig:
    """Phases: approach and grasp (the policy moves wrist and fingers), then lift (the wrist target rises
    from where the grasp left it; the policy moves only the fingers), then hold."""

    control_dt: float = positive(0.05)
    """Policy period in seconds (20 Hz; physics substeps = control_dt / timestep)."""
    grasp_time: float = positive(2.5)
    lift_time: float = positive(1.0)
    hold_time: float = 3.0
    lift_height: float = 0.12
    """How far the wrist target rises during the lift phase (m)."""
    success_height: float = 0.05
    """The paper's success: the object at least 5 cm above its resting height ..."""
    success_hold: float = 3.0
    """... kept there for 3 s."""
    fall_height: float = 0.1
    """Terminate when the object is this far below its resting height (off the table)."""
    max_object_xy: float = 0.3
    """Terminate when the object is pushed this far away on the table (m)."""
    early_stop: bool = True
    """End an episode that can no longer succeed: no engaged link touches the object when the grasp
    phase ends (no link at all for the rdg and graspxl observations, which are not told the grasp
    type), or the object is back below success_height with no contact once the lift is done. The
    paper runs every episode to its end; on by measurement, as part of the default bundle of
    BENCHMARKS.md's learnability benchmark (its effect alone is not separated there)."""


@dataclasses.dataclass(frozen=True)
class ActionConfig:
    """a = [dw (3 position + 4 quaternion), dq (D)], each component in [-1, 1], scaled here."""

    wrist_pos_scale: float = positive(0.02)
    """Metres of wrist-target displacement per unit action per step."""
    wrist_rot_scale: float = 0.1
    """Quaternion-delta scale: dquat = normalize((1, 0, 0, 0) + scale * a[3:7])."""
    joint_scale: float = 0.15
    """Radians of joint-target displacement per unit action per step."""
    joint_mode: Literal["current", "target", "template"] = "target"
    """What the joint delta adds to: current, the joints now (the paper's qbar = q + dq: a zero action
    lets a finger go slack, so holding a grip takes a positive action every step); target, the previous
    target (qbar = qbar- + dq, kept within joint_lead of q: a zero action keeps squeezing); template,
    the commanded q_ref (qbar = q_ref + joint_residual * a: a zero action holds the template, and
    exploration noise jitters around it instead of accumulating). Default target: against current, the
    only key that differs (learnability runs B2 vs B1, BENCHMARKS.md), it doubled success and r_o and
    kept alpha_mimic higher at the same iteration; template kept alpha_mimic at 0.96 but learned to
    lift more slowly (B3)."""
    joint_lead: float = 0.25
    """target mode: how far the joint target may lead the joints (rad); the grip's torque is kp times
    this at most (the force range caps it too)."""
    joint_residual: float = 0.6
    """template mode: radians of target offset from q_ref per unit action."""


@dataclasses.dataclass(frozen=True)
class ResetConfig:
    """Initial conditions: taxonomy, target wrist orientation and initial wrist position."""

    elevation_deg: tuple[float, float] = (15.0, 75.0)
    """Approach elevation range above the table plane (degrees)."""
    roll_deg: float = 30.0
    """Uniform roll of the wrist about the approach direction, +- this (degrees)."""
    standoff: tuple[float, float] = (0.05, 0.12)
    """Initial palm distance from the object's surface along the approach direction (m)."""
    position_noise: float = 0.02
    """Uniform noise on the initial wrist position, per axis (m)."""
    min_wrist_height: float = 0.04
    yaw: bool = True
    """Random object yaw about the table normal."""
    preshape: float = 0.0
    """Start the fingers at q_open + preshape * (q_ref - q_open), within the joint limits: 0 the open
    hand, 1 the template."""
    start: Literal["open", "pregrasp"] = "pregrasp"
    """open: the fingers start as `preshape` says. pregrasp (default): the template's pre-grasp, digits
    the template leaves out at q_ref and each joint of an engaged digit opened `pregrasp_open` from q_ref
    toward the open hand, so alpha_mimic is 1 from the first step (the paper does not say how the hand
    starts; the open hand starts 15 of the 30 types below alpha_mimic 0.015, where r_o gives no signal,
    and learned 0.3 % against 1.7 % half-way shaped, BENCHMARKS.md runs 4, 5). Only observations that
    carry the grasp type start pre-shaped: rdg and graspxl start open."""
    facing: Literal["palm", "grasp"] = "palm"
    """The hand point placed `standoff` outside the object along the approach direction at the start:
    palm, the palm pad; grasp, the template's grasp centre (the mean of its engaged pads at q_ref, the
    point r_h's hand_centre=grasp pulls to the object), which for a pinch lies 8-10 cm from the palm
    along the fingers and out of the palm, so that approaching straight in brings the pads around the
    object instead of the fingers over it. Only observations that carry the grasp type start this way
    (rdg and graspxl face with the palm). The paper randomizes the initial wrist position without
    saying about which point. Default palm by measurement: grasp did not move the precision pair (run P8
    against P1, BENCHMARKS.md: 0.3 % against 0.0-0.4 % at 1.2 M steps), nor the 30-type benchmark with
    lambda_off=0.1 (row B6 against B5: 6.6 % against 7.3 % at 1.4 M steps)."""
    pregrasp_open: float = 0.4
    """How far each engaged joint starts from q_ref toward the open hand in the pregrasp start (rad);
    below reward.tau_act, so the start is inside the mimic margin."""


@dataclasses.dataclass(frozen=True)
class ObservationConfig:
    """Blocks of the teacher observation; switch one off for an ablation (e.g. bps=false)."""

    kind: ObservationName = "grit"
    """grit: the blocks below. rdg, graspxl: the baselines' teacher observations on our state, with
    the wrist target but no grasp type (the paper's Fig. 4; shared/docs/baselines.md); the switches
    below apply to grit only."""
    hand_state: bool = True
    """s_h = [q, qbar- - q, v_w, w_w, v_o, w_o, c, f]."""
    grasp_command: bool = True
    """o_g = [q_ref - q, b, wbar_w]."""
    x_rel: bool = True
    d_hand: bool = True
    d_table: bool = True
    bps: bool = True
    bps_points: int = positive(128)
    bps_radius: float = positive(0.15)
    """Basis points uniform in a ball of this radius centred on the palm (m)."""
    force_scale: float = positive(5.0)
    """Contact forces are observed as log1p(f / force_scale)."""
    grid_kernel: Literal["warp", "torch"] = "warp"
    """How the object grids (d_hand, BPS) are looked up: one warp kernel, or torch's gathers (the reference,
    the same values to float rounding; about 3x slower per query at 128 worlds on a 2-core CPU, BENCHMARKS.md;
    `python -m grit_cli.bench.grid`)."""
    phase: bool = False
    """Append the episode phase to the actor's observation (grit only): the grasp phase's elapsed
    fraction and the lift's. Without it the actor infers the lift from the wrist's motion. Off by
    measurement: on top of the defaults it learned less and kept the template worse (learnability row B4,
    BENCHMARKS.md: alpha_mimic 0.41 against 0.66)."""


@dataclasses.dataclass(frozen=True)
class RdgRewardConfig:
    """RobustDexGrasp's reward coefficients, the authors' defaults (shared/docs/baselines.md, RDG):
    r = r_dis + r_contact + r_height + r_reg; impulses are force x control period."""

    distance: float = 0.5
    """r_dis = -distance * sum_l w_l d_l (link-to-object distance) ..."""
    distance_tip: float = 4.0
    distance_thumb_tip: float = 2.0
    distance_link: float = 1.0
    """... with w_l: fingertips x4, the thumb tip x2, other links x1."""
    contact: float = 1.5
    """r_contact: contact * sum_l w_l c_l ..."""
    contact_tip: float = 3.0
    contact_thumb_tip: float = 2.0
    contact_palm: float = 0.0
    contact_link: float = 1.0
    """... with w_l: fingertips x3, the thumb tip x2, the palm 0, other links x1 ..."""
    impulse: float = 1.0
    impulse_clip: float = 0.1
    """... + impulse * sum_l min(impulse_l, impulse_clip) (N s)."""
    height: float = 0.03
    height_scale: float = 50.0
    height_min: float = 0.002
    height_max: float = 0.02
    """r_height: height * sum_l log(height_scale * clip(h_l, height_min, height_max)) (h_l: link height
    above the table, m) ..."""
    table_contact: float = 1.0
    table_impulse: float = 0.5
    """... - table_contact * (table contacts) - table_impulse * (table impulses)."""
    wrist_speed: float = 1.0
    wrist_fast: float = 0.25
    wrist_fast_factor: float = 10.0
    """r_reg: -wrist_speed * |v_w|, times wrist_fast_factor above wrist_fast (m/s) ..."""
    wrist_angular_speed: float = 0.1
    object_speed: float = 15.0
    object_angular_speed: float = 0.2
    object_displacement: float = 5.0
    """... - wrist_angular_speed |w_w| and, in the grasp phase only, - object_speed |v_o|
    - object_angular_speed |w_o| - object_displacement |x_obj - x_obj,0|."""


@dataclasses.dataclass(frozen=True)
class GraspXLRewardConfig:
    """GraspXL's reward coefficients, the authors' defaults (shared/docs/baselines.md, GraspXL):
    r = r_goal + r_grasp with the whole object surface graspable (no part labels here)."""

    direction: float = 0.01
    centre: float = 10.0
    """r_goal = -direction ||d_w - d_trgt|| - centre ||x_rel|| (hand centre to object, m)."""
    contact: float = 1.0
    impulse: float = 0.5
    impulse_cap: float = 5.0
    """r_grasp: contact * sum_l c_l + impulse * sum_l impulse_l, each force capped at impulse_cap x the
    object's weight ..."""
    closeness: float = 0.3
    closeness_sharpness: float = 20.0
    """... + closeness * sum_l exp(-closeness_sharpness d_l) ..."""
    wrist_speed: float = 0.001
    wrist_angular_speed: float = 0.0001
    object_speed: float = 1.5
    object_angular_speed: float = 0.01
    velocity_floor: float = 0.75
    """... + max(-wrist_speed |v_w|^2 - wrist_angular_speed |w_w|^2 - object_speed |v_o|^2
    - object_angular_speed |w_o|^2, -velocity_floor)."""


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """r = r_h * alpha_h + r_o * alpha_o - r_pen, and the baselines' additive formulations."""

    formulation: RewardName = "grit"
    gamma_r: float = 10.0
    """r_h: hand-centre proximity exp(-gamma_r ||x_rel||)."""
    hand_centre: Literal["palm", "grasp"] = "grasp"
    """The hand point of r_h's proximity term: palm, the palm pad (x_rel as observed); grasp, the
    template's grasp centre (the mean of its engaged pads p, in the hand frame), which is where the
    object sits in a palm-free grasp such as a pinch. Default grasp, as part of the measured default
    bundle (BENCHMARKS.md; its effect alone is not separated)."""
    gamma_l: float = 20.0
    """r_h: link-wise object distance exp(-gamma_l ||d_link||)."""
    gamma_dir: float = 2.0
    """alpha_dir = exp(-gamma_dir ||d_w - d_trgt||)."""
    gamma_v: float = 1.0
    eta: float = 0.1
    """alpha_vel = exp(-gamma_v (||v_w||^2 + eta ||w_w||^2))."""
    gamma_a: float = 0.05
    """alpha_act = exp(-gamma_a ||da_t - da_{t-1}||^2)."""
    lambda_d: float = 0.5
    lambda_c: float = 1.0
    lambda_i: float = 0.5
    """r_o = sum_l b_l [lambda_d n.n_ref + lambda_c c + lambda_i f]."""
    r_o_norm: Literal["sum", "mean"] = "mean"
    """sum: the paper's r_o, which grows with the number of engaged links (2 to 15); mean: divided by
    L+ = sum b like r_h's link term, so every template's r_o is on one scale. Default mean, as part of
    the measured default bundle (BENCHMARKS.md; its effect alone is not separated)."""
    r_o_force: Literal["magnitude", "opposing"] = "magnitude"
    """r_o's force f_l: magnitude, the paper's (the link's whole contact force); opposing, only the
    part the rest of the hand's contacts oppose (rewards.opposing_force), so that pressing the object
    into the table earns nothing and squeezing it does. r_pen counts the whole force either way."""
    r_o_contact: Literal["touch", "opposing"] = "touch"
    """r_o's contact c_l (and the alignment it weights): touch, the paper's (1 when the link touches the
    object); opposing, the fraction of the link's force that the rest of the hand opposes, so that a hand
    lying on the object earns no r_o and pads that grip it do. r_pen counts every touch either way."""
    force_ref: float = positive(5.0)
    """f in rewards is min(force / force_ref, 1) (N)."""
    gamma_ov: float = 1.0
    eta_o: float = 0.1
    """alpha_vel (object) = exp(-gamma_ov (||v_o||^2 + eta_o ||w_o||^2))."""
    gamma_xy: float = 10.0
    """alpha_xy = exp(-gamma_xy ||x_obj^xy||)."""
    gamma_m: float = 5.0
    tau_act: float = 0.5
    tau_rest: float = 0.2
    """alpha_mimic = exp(-gamma_m L_mimic) with margins tau_act (engaged digits), tau_rest (others)."""
    lambda_un_c: float = 0.5
    lambda_un_i: float = 0.5
    """r_pen: unintended (hand-table) contacts and impulses."""
    lambda_off: float = at_least(0.1, 0.0)
    """r_pen's off-template term is lambda_off (lambda_c c + lambda_i f) on the links the template leaves
    out; 1 is the paper's (the same lambda_c, lambda_i as r_o). At 1 a lift held partly by such links (a
    folded resting finger, the phalanges behind a pinch's pads) earns less than pressing the object into
    the table, and the precision types never lift. Default 0.1, measured (BENCHMARKS.md, runs P10 and B5):
    success 0.4 -> 5.1 % on the precision pair and 1.0 -> 7.3 % on the 30-type benchmark, contact
    precision 0.86 -> 0.72."""
    w_mimic: float | None = None
    """Weight of alpha_mimic added to the additive formulations (naive-sum: r = r_h + r_o - r_pen +
    w_mimic * alpha_mimic; rdg, graspxl: their reward + w_mimic * alpha_mimic, the paper's Fig. 5
    retraining). None: 1 for naive-sum, 0 for rdg and graspxl (their own rewards). grit: unused."""
    tau_eval: float = 0.3
    """MJE tolerance of the paper's metric."""
    rdg: RdgRewardConfig = dataclasses.field(default_factory=RdgRewardConfig)
    """The rdg formulation's coefficients."""
    graspxl: GraspXLRewardConfig = dataclasses.field(default_factory=GraspXLRewardConfig)
    """The graspxl formulation's coefficients."""

    @property
    def mimic_weight(self) -> float:
        """w_mimic as the additive formulations use it (0 for grit, which gates with alpha_mimic)."""
        if self.formulation == "grit":
            return 0.0
        if self.w_mimic is not None:
            return self.w_mimic
        return 1.0 if self.formulation == "naive-sum" else 0.0


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Everything the grasping environment needs besides the hand, templates and objects."""

    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)
    episode: EpisodeConfig = dataclasses.field(default_factory=EpisodeConfig)
    action: ActionConfig = dataclasses.field(default_factory=ActionConfig)
    reset: ResetConfig = dataclasses.field(default_factory=ResetConfig)
    obs: ObservationConfig = dataclasses.field(default_factory=ObservationConfig)
    reward: RewardConfig = dataclasses.field(default_factory=RewardConfig)
    max_qvel: float = positive(200.0)
    """A world whose velocities exceed this (or turn NaN) has exploded: it is reset and counted."""

    @property
    def nsubsteps(self) -> int:
        """Physics steps per control step (GraspEnv checks that control_dt is a whole multiple)."""
        return round(self.episode.control_dt / self.physics.timestep)


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    """The scene's depth camera and its imperfections; defaults model a RealSense-class sensor at 0.65 m."""

    distance: float = positive(0.65)
    """Nominal distance from the camera to the table centre (m)."""
    azimuth_deg: float = signed(-45.0)
    elevation_deg: float = 35.0
    """Nominal viewing direction: azimuth about the table normal, elevation above the table plane."""
    distance_range: float = 0.05
    azimuth_range_deg: float = 20.0
    elevation_range_deg: float = 10.0
    look_at_range: float = 0.03
    """Per-episode pose randomization: uniform +- these around the nominal pose and look-at point."""
    fov_deg: float = positive(58.0)
    """Full field of view of the sensor; points outside the cone are not seen."""
    rays: int = positive(20)
    """Rays per side of the pixel grid over the object's region of interest (a detector's crop)."""
    roi_margin: float = positive(1.05)
    """The crop covers the silhouette of the object's bounding sphere times this."""
    min_range: float = positive(0.15)
    max_range: float = positive(2.0)
    """Depth range of the sensor (m)."""
    depth_noise: tuple[float, float, float] = (0.0012, 0.0019, 0.4)
    """Axial noise sigma(z) = a + b (z - z0)^2 (m), Nguyen et al. 2012's Kinect model: (a, b, z0)."""
    noise_scale: float = 1.0
    """Multiplies the axial and lateral noise (0: noise-free depth)."""
    lateral_noise: float = 0.0015
    """Lateral noise sigma per metre of range (rad): about a pixel of a 640-pixel, 58-degree sensor."""
    dropout: float = 0.1
    """Probability that a pixel returns no depth."""
    outliers: float = 0.01
    """Probability that a returned depth is off by up to outlier_range (mixed pixels, mask bleed)."""
    outlier_range: float = 0.05
    calib_pos: float = 0.003
    calib_rot_deg: float = 0.5
    """Per-episode extrinsic calibration error (sigma of the translation, m, and of the rotation)."""
    update: Literal["every_step", "at_reset"] = "every_step"
    """every_step: a new view each control step; at_reset: only the episode's first view (the paper's
    limitation: the policy relies on the initial visual observation)."""
    min_points: int = positive(8)
    """With fewer visible object points than this, the previous cloud is kept (the hand hides the object)."""


@dataclasses.dataclass(frozen=True)
class StudentObsConfig:
    """The student's observation: partial point cloud features, proprioception, o_g and a history window."""

    points: int = positive(200)
    """n: points in the partial cloud (resampled from the visible hits)."""
    history: int = positive(10)
    """k: past steps of (q, qbar- - q, a-) the LSTM encoder reads."""
    bps: bool = True
    """Wrist-centred BPS distances to the partial cloud (the teacher's basis points)."""
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)


@dataclasses.dataclass(frozen=True)
class ProtocolConfig:
    """How many trials, from where; what the environment randomizes is the run's task config."""

    directions: int = positive(8)
    """Approach directions around the object, 360/directions degrees apart (the paper: 8, 45 degrees)."""
    trials: int = positive(30)
    """Trials per direction, each from a randomized initial wrist position (the paper: 30)."""
    elevation_deg: float = 30.0
    """Approach elevation above the table plane, the same for every trial (degrees)."""
    object_yaw_deg: float = signed(0.0)
    """Object yaw about the table normal, the same for every trial: the object pose is fixed."""
    seed: int = 0
    """Seed of the random trial starts, keyed with each trial's index (shards start them as the whole run)."""
    warmup_steps: int = 2
    """Environment steps before the protocol starts (compilation, graph capture), discarded and untimed."""
    max_envs_cpu: int = positive(32)
    """Most worlds on the cpu backend when --num-envs is not given."""
    max_envs_gpu: int = positive(16384)
    """Most worlds on the warp backend when --num-envs is not given."""
