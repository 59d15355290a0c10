"""Every file contract of grit in one place: schema versions, manifests, atomic writes, readers.

Each stage writes an artifact (a folder or a file) together with a `manifest.json` that records
the producing command line, the resolved config, the content hashes of its input artifacts, the
grit version and the time. Readers validate what they open and fail with one sentence that names
the file and the fix. Writes go to a temporary name in the same folder and are renamed into place,
so an interrupted write never leaves a half-written artifact behind.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import os
import re
import shutil
import sys
import uuid
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from grit_cli import __version__
from grit_cli.errors import GritError

MANIFEST_NAME = "manifest.json"


@dataclasses.dataclass(frozen=True)
class ArtifactKind:
    """One kind of artifact: the stage that writes it, its schema version and its main files."""

    name: str
    stage: str  # the grit subcommand that writes it
    schema: int
    files: tuple[str, ...]  # files that must exist inside the artifact folder


# The contracts. Bump a schema when a reader of the old layout would misread the new one.
ASSETS = ArtifactKind("object set", "assets", 1, ("objects.h5",))
TEMPLATES = ArtifactKind("taxonomy templates", "templates", 1, ())
TEACHER = ArtifactKind("teacher run", "train-teacher", 1, ("config.json",))
STUDENT = ArtifactKind("student run", "distill", 1, ("config.json",))
EVAL = ArtifactKind("evaluation", "eval", 1, ("trials.h5", "summary.json"))
PLAN = ArtifactKind("grasp plan", "plan", 1, ())

# --- grasp templates (grit templates -> env, eval, plan); reader: grit_cli.taxonomy.templates.
# taxonomies/<hand>/ holds one <slug>.json per template (the 30 Feix types, and custom grasps),
# manifest.json and contact_sheet.png. A template: "schema", "hand", "feix_id" (null: a custom
# grasp of its own), "name", "slug", "custom", "class", "opposition", "thumb", "virtual_fingers"
# {"vf1", "vf2"}, "finger_group" ("2-3" | "4-5", from b), "description", "frame", "actuators"
# (the D actuator keys, the order of q_ref), "q_ref" (D, rad, actuator space = actuator_length),
# "links" (the L link keys), "b" (L, 0 | 1), "p" and "n" (L x 3, in the hand frame, the site
# "wrist": +z out of the palm, +x towards the fingertips; zeros where b = 0).
TEMPLATE_JSON_SCHEMA = 1
# --- end of grasp templates

# --- grasp plans (grit plan -> grit eval --plan, robot stacks); reader: grit_cli.plan.load_plans.
# A plan folder holds plan.json (one input) or plans.json ({"schema": 1, "plans": {name: plan}}),
# <name>.annotated.png (the image with the candidate axes) and manifest.json. A plan: "schema",
# "taxonomy" {"id" (Feix), "name", "slug"}, "wrist_quat_wxyz" (unit quaternion, w first: hand
# frame -> world), "approach" (unit vector, world, wrist -> object = the hand's +z, the palm
# normal; the hand's +x points from the wrist to the fingertips), "candidate" (index of the
# chosen candidate pose), "backend" (gemini | openai | offline), "model", "rationale", "raw"
# (the answer text as received), "task", "image" (path or null), "created" (ISO time); plus
# context: "category", "object" (geometry), "frame" (world | table | default | object),
# "camera" (intrinsics, world_to_camera in OpenCV axes), "candidates", "attempts", "fallback".
# World frames are z-up; for object sets the world is the object's mesh frame.
PLAN_JSON_SCHEMA = 1
PLAN_FILE = "plan.json"
PLANS_FILE = "plans.json"
PLAN_REQUIRED_KEYS = (
    "schema",
    "taxonomy",
    "wrist_quat_wxyz",
    "approach",
    "candidate",
    "backend",
    "model",
    "rationale",
    "raw",
    "task",
    "image",
    "created",
)
# --- end of grasp plans

# --- object sets (grit assets -> env, eval); reader: grit_cli.assets.objectset.load_object_set.
# objects/<set>/ holds objects.h5, meshes/<name>/{visual.obj,hulls.obj,model.xml}, manifest.json
# (extra.objects: per-object summary rows with quality; extra.failures: name + reason) and a
# git-ignored cache/. objects.h5 root attrs: grit contract, set_name, names (JSON list, set
# order), surface_points, grid_resolution, grid_margin, frame, units. Group objects/<name>:
# attrs category, label, split, source, source_hash, mass (kg), rest_height (m), quality (JSON);
# inertia (3,) principal moments, inertia_quat (4,) wxyz, friction (3,), extents (3,),
# source_transform (4,4) source mesh -> object frame; hulls/{vertices (V,3), faces (F,3) local
# to each hull, vertex_count (H,), face_count (H,)}; surface/{points, normals} (N,3);
# mesh/{vertices, faces} (the watertight surface); grid/{distance (R,R,R), closest (R,R,R,3)},
# grid attrs origin (3,), spacing. Object frame: origin at the COM, canonical rest = identity.
ASSETS_H5 = "objects.h5"
# --- end of object sets

# --- teacher runs (grit train-teacher -> distill, eval); readers: grit_cli.rl.run_dir.open_run,
# grit_cli.rl.policy.load_policy, grit_cli.rl.metrics.read_metrics. runs/<name>/ holds:
# config.json (written before training starts, rewritten on each resume: "schema", "options"
# (taxonomy, objects, split, hand, templates, num_envs, device, backend, seed, world_size),
# "config" (TeacherConfig: ppo, network, run, task), "rsl_rl" (the OnPolicyRunner train_cfg),
# "env" (templates: slugs in command order, objects: names, world -> object w % len, num_actions,
# obs_dims {"policy", "critic"}), "inputs" (path -> hash), "invocations" (start_iteration,
# iterations, command, created)); checkpoints/model_<it>.pt (rsl-rl 5.x checkpoint: actor/critic
# state dicts with the observation normalizers, optimizer state, "iter" = index of the last
# completed iteration, infos["grit"] = {iterations, env_steps, train_time_s, torch_rng}); tb/
# (TensorBoard events, same names as metrics.h5); metrics.h5; manifest.json (rewritten at every
# checkpoint; extra: status running|stopped|interrupted|finished, iterations, env_steps,
# checkpoint, last metrics). metrics.h5: root attrs = grit contract, columns (JSON list), rows,
# run; one 1-D dataset per column, one row per completed iteration 0..rows-1: iteration and
# env_steps (int64, env steps summed over ranks) and float64 train/* (success_rate, precision,
# mje, success_rate_2_3, lift_height, failed_rate, squeeze, episode_return, episode_length, episodes: over
# the episodes that ended in the iteration, nan when none did), reward/<term> (mean per step),
# loss/* (value, surrogate, entropy, learning_rate), policy/action_std, perf/* (total_steps_per_s
# = env steps / (collection + learning) wall time, collect_steps_per_s, env_steps_per_s = env
# steps / time inside env.step, collect_time_s, learn_time_s, env_time_s), time_s (cumulative).
TEACHER_CONFIG_SCHEMA = 1
TEACHER_CONFIG = "config.json"
TEACHER_METRICS = "metrics.h5"
TEACHER_CHECKPOINTS = "checkpoints"
TEACHER_TB = "tb"
# --- end of teacher runs

# --- student runs (grit distill -> eval, robot stacks); readers: grit_cli.rl.student_run.open_student_run,
# grit_cli.rl.student_policy.load_student. runs/<name>/ has the teacher run layout (config.json,
# checkpoints/model_<it>.pt, tb/, metrics.h5, manifest.json) plus student.onnx and student_spec.json.
# config.json: "schema", "kind": "distill", "options" (teacher, objects, split, hand, templates,
# num_envs, device, backend, seed, bc_iterations, rl_iterations), "config" (DistillConfig: obs,
# network, bc, rl, ppo, run, check, final_check), "teacher" (run, checkpoint, hash, iterations,
# env_steps, obs_dims, num_actions, task = the TaskConfig the env runs), "rsl_rl" (train_cfg: StudentPPO,
# StudentModel actor on the "student" group, MLPModel critic on "critic"), "env" (templates,
# objects, num_actions, obs_dims, layout: the "student" group's blocks [name, size] in order, history
# k and frame size last), "inputs", "invocations". Checkpoints: rsl-rl PPO's (actor = the student,
# critic) + infos["grit"]; "iter" past bc_iterations - 1 means the PPO phase. metrics.h5: the teacher
# runs' file (same stamp and columns) plus loss/action_imitation, loss/contact_recon and distill/*
# (phase 0 DAgger | 1 PPO, rho, teacher_mix, action_mse, contact_accuracy, contact_precision,
# contact_recall, contact_f1, force_mae in N over true contacts; measured on each iteration's fresh
# rollout before it is trained on). student.onnx (opset 18, batch dim dynamic): inputs points (B, n, 3)
# m wrist frame, points_valid (B, 1), pads (B, L, 3) m wrist frame, pad_height (B, L) m, proprio
# (B, 2D + 6), command (B, D + L + 7), history (B, k, 2D + A) oldest first; outputs actions (B, A) in
# [-1, 1] and contacts (B, 2L) = (c_hat, log1p(f_hat / force_scale)). student_spec.json ("schema":
# STUDENT_SPEC_SCHEMA): every input and output with component order, units, frames, the action rule,
# the normalizer statistics (applied inside the graph), the BPS basis, the camera model, sha256.
# manifest extra: status, iterations, phase, checkpoint, metrics, onnx (max abs error vs torch), check
# (teacher and student success on the same protocol, contact reconstruction of the student).
STUDENT_CONFIG_SCHEMA = 1
STUDENT_ONNX = "student.onnx"
STUDENT_SPEC = "student_spec.json"
STUDENT_SPEC_SCHEMA = 1
# --- end of student runs

# --- evaluations (grit eval -> grit eval --merge/--compare, grit plan --success-table); readers:
# grit_cli.eval.trials.read_trials, grit_cli.plan.success_table.load_success_table. evals/<run>/
# <objects>_<mode>[_shard-i-of-n]/ holds trials.h5, summary.json (schema 1: overall success with
# Wilson 95 % interval, precision, mje, by_category, by_taxonomy, finger_groups, matrix, best_worst,
# oracle, timing, protocol, policy), tables/*.md|csv, plots/*.png, report.md, success_table.json
# ({"schema": 1, "success": {slug: {category: rate}}}, modes all and fixed), videos/*.mp4,
# manifest.json. trials.h5: root attrs = grit contract, objects, categories, taxonomies (slugs),
# taxonomy_names, feix_ids, finger_groups (JSON lists the index columns point into), run,
# object_set, mode (all | fixed | plan), headline, protocol (JSON), shard ("i/n" or ""), policy
# (JSON), n_trials; group trials/ with one (N,) dataset per column, rows in trial-list order:
# index int64 (position in the unsharded list), object int32, category int16, taxonomy int16,
# direction int16 (azimuth = direction * 360 / directions), trial int32, seed int64 (of the env
# generator that drew the initial wrist pose), world int32, success bool, precision float32 (NaN:
# no contact while holding), mje float32 (NaN: never held), lift_height float32 (m), length int16
# (control steps), failed bool, azimuth float32 and elevation float32 (commanded, rad).
EVAL_TRIALS = "trials.h5"
EVAL_SUMMARY = "summary.json"
# --- end of evaluations
KINDS = {k.stage: k for k in (ASSETS, TEMPLATES, TEACHER, STUDENT, EVAL, PLAN)}

# HDF5 files carry the same contract in their root attributes.
H5_ATTR_ARTIFACT = "grit_artifact"
H5_ATTR_SCHEMA = "grit_schema"


# ----------------------------------------------------------------------------- hashing


def sha256_file(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Content hash of one file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def sha256_json(obj: Any) -> str:
    """Hash of a JSON-serializable object, independent of key order."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def hash_artifact(path: str | os.PathLike) -> str:
    """Content hash of an input artifact: its manifest's output hashes if it has one, else its bytes."""
    p = Path(path)
    if p.is_dir():
        m = p / MANIFEST_NAME
        if m.exists():
            data = read_json(m, f"rebuild {p} with the grit stage that wrote it", what="a manifest")
            return sha256_json(data.get("outputs", {}))
        h = hashlib.sha256()
        for f in sorted(q for q in p.rglob("*") if q.is_file()):
            h.update(str(f.relative_to(p)).encode())
            h.update(sha256_file(f).encode())
        return h.hexdigest()
    return sha256_file(p)


# ----------------------------------------------------------------------------- atomic writes


_TMP_RE = re.compile(r"^\.(?P<name>.+)\.(?P<tag>tmp|old)-(?P<pid>\d+)-[0-9a-f]{8}$")


def _tmp_name(final: Path, tag: str = "tmp") -> Path:
    return final.with_name(f".{final.name}.{tag}-{os.getpid()}-{uuid.uuid4().hex[:8]}")


@contextlib.contextmanager
def atomic_path(final: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `final`; rename it into place only if the block succeeds."""
    final = Path(final)
    if final.is_dir():
        raise GritError(f"{final} is a folder: give a file name to write to")
    if final.parent.exists() and not final.parent.is_dir():
        raise GritError(f"{final.parent} is a file, not a folder: {final} cannot be written there")
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(final)
    try:
        yield tmp
        if not tmp.exists():
            raise RuntimeError(f"atomic write of {final} produced no file")
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


def _owned(folder: Path, owner: ArtifactKind | str) -> bool:
    """Whether `folder` is an earlier output of the same kind (a manifest of that stage, or a marker file)."""
    if isinstance(owner, str):
        return (folder / owner).is_file()
    try:
        data = json.loads((folder / MANIFEST_NAME).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and data.get("artifact") == owner.stage


def check_replaceable(final: str | os.PathLike, owner: ArtifactKind | str, what: str | None = None) -> None:
    """Refuse to write an output folder over a file or over a folder of something else.

    A missing or empty folder is fine, and so is an earlier output of the same kind (`owner`: its
    ArtifactKind, or the name of a file only that output holds)."""
    final = Path(final)
    what = what or (owner.name if isinstance(owner, ArtifactKind) else "folder of this command")
    if not final.exists() and not final.is_symlink():
        return
    if not final.is_dir():
        raise GritError(
            f"{final} is a file, not a folder: give a new folder (or an earlier {what}) to write to"
        )
    if any(final.iterdir()) and not _owned(final, owner):
        raise GritError(
            f"{final} holds files that are not an earlier {what}: refusing to replace them; "
            "give a new or empty folder"
        )


@contextlib.contextmanager
def atomic_dir(final: str | os.PathLike, owner: ArtifactKind | str | None = None) -> Iterator[Path]:
    """Yield a temporary folder beside `final`; swap it into place only if the block succeeds.

    With `owner`, `final` must be new, empty or an earlier output of that kind (check_replaceable),
    checked before any work. The old folder is moved aside as `.NAME.old-PID-*` for the instant of the
    swap; if the process dies in that instant, `clean_stale_tmp` puts it back."""
    final = Path(final)
    if owner is not None:
        check_replaceable(final, owner)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(final)
    tmp.mkdir()
    try:
        yield tmp
        old = None
        if final.exists():
            old = _tmp_name(final, "old")
            os.replace(final, old)
        os.replace(tmp, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | os.PathLike, obj: Any) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=str) + "\n")


def clean_stale_tmp(folder: str | os.PathLike) -> int:
    """Remove temporaries left by a killed process (their pid is gone); returns how many.

    An old folder moved aside by a swap that was killed before the new one took its place is put
    back rather than removed."""
    n = 0
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    for p in sorted(folder.glob(".*.*-*")):
        m = _TMP_RE.match(p.name)
        if m is None or int(m["pid"]) == os.getpid() or _pid_alive(int(m["pid"])):
            continue
        final = folder / m["name"]
        if m["tag"] == "old" and not final.exists():
            os.replace(p, final)
        else:
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
        n += 1
    return n


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# ----------------------------------------------------------------------------- manifests


@dataclasses.dataclass
class Manifest:
    """What produced an artifact, so that it can be trusted, reproduced and skipped when unchanged."""

    artifact: str  # ArtifactKind.stage
    schema: int
    config: dict[str, Any]
    inputs: dict[str, str]  # input artifact path -> content hash
    outputs: dict[str, str]  # file path relative to the artifact -> content hash
    command: list[str] = dataclasses.field(default_factory=lambda: list(sys.argv))
    grit_version: str = __version__
    created: str = dataclasses.field(
        default_factory=lambda: _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    )
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Manifest:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def hash_outputs(folder: str | os.PathLike, exclude: tuple[str, ...] = (MANIFEST_NAME,)) -> dict[str, str]:
    """Content hashes of every file in an artifact folder, by relative path."""
    folder = Path(folder)
    out = {}
    for f in sorted(q for q in folder.rglob("*") if q.is_file()):
        rel = str(f.relative_to(folder))
        if rel in exclude or f.name.startswith(".") or "/cache/" in f"/{rel}":
            continue
        out[rel] = sha256_file(f)
    return out


def write_manifest(
    folder: str | os.PathLike,
    kind: ArtifactKind,
    config: Mapping[str, Any],
    inputs: Mapping[str, str] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Manifest:
    """Hash the folder's files and write its manifest atomically."""
    folder = Path(folder)
    m = Manifest(
        artifact=kind.stage,
        schema=kind.schema,
        config=dict(config),
        inputs=dict(inputs or {}),
        outputs=hash_outputs(folder),
        extra=dict(extra or {}),
    )
    write_json_atomic(folder / MANIFEST_NAME, m.to_json())
    return m


def read_manifest(folder: str | os.PathLike, kind: ArtifactKind) -> Manifest:
    """Read and validate the manifest of an artifact folder written by `kind.stage`."""
    folder = Path(folder)
    rerun = f"rerun grit {kind.stage}"
    if not folder.exists():
        raise GritError(f"{folder} does not exist: run grit {kind.stage} to create it, or check the path")
    path = folder / MANIFEST_NAME
    if not path.exists():
        raise GritError(f"{folder} has no {MANIFEST_NAME}, so it is not a finished {kind.name}: {rerun}")
    data = read_json(path, rerun)
    try:
        if not isinstance(data, dict):
            raise TypeError(f"a JSON {type(data).__name__}, not an object")
        m = Manifest.from_json(data)
    except (TypeError, ValueError) as e:
        raise GritError(f"{path} is not a valid manifest ({e.__class__.__name__}): {rerun}") from e
    if m.artifact != kind.stage:
        raise GritError(f"{folder} was written by grit {m.artifact}, not grit {kind.stage}: check the path")
    if m.schema != kind.schema:
        raise GritError(
            f"{folder} was written by grit {kind.stage} with schema {m.schema}; "
            f"this grit reads schema {kind.schema}: {rerun}"
        )
    for name in kind.files:
        if not (folder / name).exists():
            raise GritError(f"{folder / name} is missing from the {kind.name}: {rerun}")
    return m


def read_json(path: str | os.PathLike, fix: str, what: str = "", schema: int | None = None) -> Any:
    """The JSON in `path`, or GritError with one sentence naming the file and `fix` (the stage to rerun).

    With `what` ("a run's config") the file must hold an object; with `schema`, its "schema" must be it."""
    path = Path(path)
    if not path.is_file():
        raise GritError(f"{path} does not exist: {fix}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise GritError(f"{path} is not valid JSON ({e.__class__.__name__}): {fix}") from None
    if (what or schema is not None) and not isinstance(data, dict):
        raise GritError(f"{path} is a JSON {type(data).__name__}, not {what or 'an object'}: {fix}")
    if schema is not None and data.get("schema") != schema:
        raise GritError(f"{path} has schema {data.get('schema')}; this grit reads schema {schema}: {fix}")
    return data


@contextlib.contextmanager
def reading(path: str | os.PathLike, fix: str) -> Iterator[None]:
    """Turn what a well-formed but inconsistent artifact makes its reader raise (a missing key, a list
    where an object belongs, a string where a number belongs) into one sentence naming the file."""
    try:
        yield
    except GritError:
        raise
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as e:
        raise GritError(f"{path} is incomplete or inconsistent ({e.__class__.__name__}: {e}): {fix}") from e


def verify_outputs(folder: str | os.PathLike, manifest: Manifest) -> list[str]:
    """Files whose content no longer matches the manifest (missing or changed)."""
    folder = Path(folder)
    bad = []
    for rel, digest in manifest.outputs.items():
        f = folder / rel
        if not f.exists() or sha256_file(f) != digest:
            bad.append(rel)
    return bad


def up_to_date(
    folder: str | os.PathLike,
    kind: ArtifactKind,
    config: Mapping[str, Any],
    inputs: Mapping[str, str],
    upgrade: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
) -> bool:
    """True when `folder` holds a valid artifact made from the same config and inputs. `upgrade` reads
    the stored config as the current code would (keys added since filled in), so that a new key whose
    value is what the artifact was made with does not make it stale."""
    try:
        m = read_manifest(folder, kind)
        stored = upgrade(m.config) if upgrade is not None else m.config
    except GritError:
        return False
    return (
        sha256_json(stored) == sha256_json(dict(config))
        and m.inputs == dict(inputs)
        and m.grit_version == __version__
        and not verify_outputs(folder, m)
    )


# ----------------------------------------------------------------------------- HDF5


def h5_stamp(f: Any, kind: ArtifactKind) -> None:
    """Mark an open, writable h5py.File with the artifact contract."""
    f.attrs[H5_ATTR_ARTIFACT] = kind.stage
    f.attrs[H5_ATTR_SCHEMA] = kind.schema
    f.attrs["grit_version"] = __version__


def open_h5(path: str | os.PathLike, kind: ArtifactKind):
    """Open an HDF5 file of `kind` for reading, or fail with one sentence naming the file and the fix."""
    import h5py

    path = Path(path)
    rerun = f"rerun grit {kind.stage}"
    if not path.exists():
        raise GritError(f"{path} does not exist: run grit {kind.stage} to create it, or check the path")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise GritError(f"{path} is not a readable HDF5 file (truncated or corrupt): {rerun}") from e
    artifact = f.attrs.get(H5_ATTR_ARTIFACT)
    schema = f.attrs.get(H5_ATTR_SCHEMA)
    if artifact is None or schema is None:
        f.close()
        raise GritError(f"{path} carries no grit contract (not written by grit {kind.stage}): {rerun}")
    if str(artifact) != kind.stage:
        f.close()
        raise GritError(f"{path} was written by grit {artifact}, not grit {kind.stage}: check the path")
    if int(schema) != kind.schema:
        f.close()
        raise GritError(
            f"{path} was written by grit {kind.stage} with schema {int(schema)}; "
            f"this grit reads schema {kind.schema}: {rerun}"
        )
    return f
