"""Physics and contact settings of the grasping scene (no torch or MuJoCo import: configs load fast)."""

from __future__ import annotations

import dataclasses
from typing import Literal

from grit_cli.config import positive


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """Physics and contact settings of the scene."""

    timestep: float = positive(0.01)
    """Physics step in seconds (5 substeps of the 20 Hz control). Default 10 ms by measurement (the paper
    gives none): against 5 ms, the 30-type benchmark ran 1.5x the env steps in its 40 minutes and reached
    16.4 % against 9.1 %, both finger groups above 5 % (learnability rows B10 and B8, BENCHMARKS.md); the
    scripted grip holds as much (`grit bench grip`: 33 % of trials against 31 %) and no world failed. The
    cost: MuJoCo raises a time constant to 2 timesteps, so the wrist weld tracks with 20 ms (lag about
    4 mm at 0.1 m/s, 2 mm at 5 ms), and contacts (solref 0.02) sit at that limit. 12.5 ms (4 substeps) learned
    less per sample with noslip and barely more samples on the CPU (B25 41.6 % against B26 43.9 %)."""
    integrator: Literal["euler", "implicitfast"] = "implicitfast"
    """implicitfast: stable with the position actuators' damping at this step size."""
    cone: Literal["pyramidal", "elliptic"] = "elliptic"
    """Elliptic friction cones: no pyramid-facet anisotropy in pinch grasps."""
    impratio: float = positive(1.0)
    """Friction-to-normal impedance ratio. Measured with random actions on YCB objects (32 worlds x 260
    steps, CPU backend): impratio 10 blew up 2.5 worlds per 1000 steps (light objects spun up between the
    fingers and the table), impratio 1 none (pyramidal cones with impratio 1: none either)."""
    solver_iterations: int = positive(20)
    """Newton solver cap. Measured on the warp backend (CPU device, YCB objects, random actions): mean 4.6,
    p99 9, max 14 iterations to MuJoCo's tolerance, so 20 rarely binds."""
    ls_iterations: int = positive(10)
    noslip_iterations: int = 3
    """Iterations of MuJoCo's noslip solver after the main solver (0: off, MuJoCo's default). Soft contacts
    let a held object creep through the fingers under its weight: a third of the objects a teacher had
    lifted slid out within the 3 s hold, with its finger targets held as well. Default 3 by measurement (the
    paper gives none): the 30-type benchmark reached 39.9 % (both finger groups above 36 %) against
    7.6-15.8 % for four seeds at 0, and 34.3 % at 1 M steps against 8.6-10.6 % (rows B21 and B14,
    BENCHMARKS.md); gpu30's checkpoint, trained at 0, lifts 69.5 % under the protocol on ycb6 at 10
    against 36.4 % at 0. The cost grows with the contacts: about 2x the CPU eval's time at 10; on an H100 at
    8,192 worlds, 46k env steps/s before the grasps form and 27-32k once they do."""
    noslip_block_dim: int = dataclasses.field(default=32, repr=False)  # repr: not in the scene cache's key
    """Threads per block of the noslip solver's two per-world kernels (the Cholesky of M and the
    Gauss-Seidel sweeps, one thread per world) on a GPU; 0 keeps warp's 256. Physics unchanged (the same
    threads do the same work); ignored on the CPU. Default 32 by measurement: with the gpun teacher driving
    8,192 grasping worlds on an H200, 23,438 env steps/s against 22,556 at 256 (64: 23,391), the sweep
    being 56 % of the step's device time (BENCHMARKS.md); mujoco_warp 4.2 launches it with 32 too."""
    noslip_sweep: Literal["thread", "block"] = dataclasses.field(default="block", repr=False)
    """Who runs noslip's Gauss-Seidel sweep on a card: "thread", mujoco_warp's kernel, one thread walking
    each world's friction rows; "block", grit's (`sim/noslip_sweep.py`), a block of `noslip_block_dim`
    threads a world sharing each row's dot products and qacc update. The same sweep, rows and updates in the
    same order: only the order of the sums in a dot product differs (rounding). Default "block" by
    measurement: with the gpun teacher driving 8,192 grasping worlds on an H100, 37,189 env steps/s against
    22,196 (1.68x, same machine, same 3 failed worlds), and a fresh 30-type run trained with it reached
    20.4 % at 15 card minutes against 18.7 % (BENCHMARKS.md). Elliptic cones without sleeping; otherwise
    mujoco_warp's kernel runs, as it does on the CPU (where warp runs a block as one thread). Speed only: a
    resume may change it, and the scene cache ignores it."""
    object_condim: int = positive(4)
    """Object contacts with torsional friction, so a two-finger pinch resists spinning about its axis."""
    object_friction: tuple[float, float, float] = (1.5, 0.01, 0.0001)
    """Sliding, torsional and rolling friction of the object's hulls (MuJoCo takes the larger of two geoms'
    values; the hand's are 1). Sliding 1.5 by measurement (the paper gives none): on the 30-type benchmark,
    15.8 % and 11.7 % (seeds 0 and 1) against 1.0's 12.0 % (seed 0); at equal samples the two seeds average
    12.4 % at 1 M steps and 15.3 % at 1.4 M against 11.1 and 11.2 % (rows B14, B14s1 and B13, BENCHMARKS.md),
    and the scripted grasp lifts 12.5 % against 10.1 %. The grasp keeps less close to the templates (MJE
    0.23-0.27 against 0.17)."""
    table_friction: tuple[float, float, float] = (0.8, 0.005, 0.0001)
    nconmax: int = positive(96)
    """Contacts per world for the warp backend (overflow is detected and the world reset). Measured
    with the example teacher grasping the 6 YCB objects of docs/examples (36 worlds x 260 steps, C
    MuJoCo): mean 17, p99 55, max 73 contacts per world."""
    njmax: int = positive(600)
    """Constraint rows per world for the warp backend: same run, mean 97, p99 251, max 316 (elliptic
    cones: condim 4 object contacts take 4 rows each, plus joint limits and the wrist weld)."""
    finger_kp_scale: float = positive(8.0)
    """Multiplies the position gain kp of every finger actuator (the hand description's, Menagerie's for
    the Shadow Hand: kp 0.4-1.5); force ranges stay the hand's. With joint targets q + joint_scale * a,
    the most torque a finger can press with is kp * joint_scale, so this sets the grip. Default 8 by
    measurement (the paper gives none): on the 30-type benchmark with correct contacts, 12.0 % against
    4's 6.7 %, both finger groups above 11 % (rows B13 and B12, BENCHMARKS.md), and the scripted grasp
    lifts 12.6 % against 10.1 % (its 2-3 finger types 14.2 % against 7.8 %). In `grit bench grip` (measured
    before the midphase fix) every power template held 1.13 kg at 4, some only 0.3 kg at 1 (Menagerie's)."""
