"""The options and config keys of `grit eval`, apart from the protocol's machinery: the command line reads
them without loading torch or MuJoCo."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from grit_cli.config import positive
from grit_cli.task.config import ProtocolConfig


@dataclasses.dataclass(frozen=True)
class VideoConfig:
    """Rendering of --video trials."""

    width: int = positive(640)
    height: int = positive(480)
    camera: str = "overview"
    """A camera of the scene (the scene defines 'overview', looking at the object from the front right)."""
    fps: float = 0.0
    """Frames per second of the MP4 (0: real time, one frame per control step)."""
    shadows: bool = True
    """Shadows and reflections (software OpenGL renders about 4x faster without)."""


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """Keys of --config / --set: the protocol and the videos."""

    protocol: ProtocolConfig = dataclasses.field(default_factory=ProtocolConfig)
    video: VideoConfig = dataclasses.field(default_factory=VideoConfig)


@dataclasses.dataclass(frozen=True)
class EvalOptions:
    """Options of `grit eval RUN`."""

    run: str = ""
    """The policy: a run folder (or a name under runs/), or scripted:reach-close / scripted:zero."""
    objects: str = "ycb"
    """Object set built by grit assets: a name under objects/ (ycb, robocasa, builtin) or a folder."""
    split: str = "all"
    """Objects of the set to evaluate: all, train or test."""
    only: tuple[str, ...] = ()
    """Evaluate only these objects of the set (names)."""
    taxonomy: tuple[str, ...] = ("all",)
    """all (Table I), oracle (all, headlined by the best 3 per category) or types."""
    plan: Path | None = None
    """plans.json of grit plan: each object's planned taxonomy on every direction (replaces --taxonomy)."""
    templates: Path | None = None
    """Template folder (default: the run's, else taxonomies/<hand>/)."""
    out: Path | None = None
    """Output folder (default evals/<run>/<objects>_<mode>[_shard-i-of-n] under the working directory)."""
    backend: str = "auto"
    """warp (MuJoCo Warp), cpu (mujoco.batch) or auto (warp on a GPU, cpu otherwise)."""
    device: str = "auto"
    """cuda, cuda:N, cpu or auto."""
    num_envs: int = 0
    """Worlds at once (0: every trial at once up to protocol.max_envs_*; at least one per object)."""
    shard: str = ""
    """i/n: run block i of n of the trial list (merge the shards with grit eval --merge)."""
    video: int = 0
    """Render this many trials to MP4 with the taxonomy name on screen."""
    task_set: tuple[str, ...] = ()
    """Overrides of the policy's task config, e.g. episode.hold_time=2 (changes what is measured)."""
    force: bool = False
    config: EvalConfig = dataclasses.field(default_factory=EvalConfig)
