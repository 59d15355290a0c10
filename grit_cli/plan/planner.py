"""`run_plan(opts)`: choose a grasp type and wrist pose for each input with a VLM (bounded
retries with backoff, then a clear error or the offline fallback) or the offline planner, and
write plan.json / plans.json with the annotated images and a manifest, atomically."""

from __future__ import annotations

import dataclasses
import hashlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

from grit_cli import console
from grit_cli.artifacts import (
    MANIFEST_NAME,
    PLAN,
    PLAN_FILE,
    PLAN_JSON_SCHEMA,
    PLANS_FILE,
    atomic_dir,
    check_replaceable,
    clean_stale_tmp,
    hash_artifact,
    up_to_date,
    write_json_atomic,
    write_manifest,
)
from grit_cli.config import positive, signed, to_dict
from grit_cli.errors import GritError, WorkFailed
from grit_cli.plan import inputs as plan_inputs
from grit_cli.plan.backends import DEFAULT_MODELS, BackendError, Redactor, find_key
from grit_cli.plan.backends.offline import OfflineBackend, infer_category
from grit_cli.plan.overlay import png_bytes
from grit_cli.plan.plan_file import load_plans, make_plan
from grit_cli.plan.prompt import SYSTEM, answer_schema, build_prompt
from grit_cli.plan.scene import Scene, SceneOptions, build_scene
from grit_cli.plan.schema import Answer, AnswerInvalid, parse_answer
from grit_cli.plan.success_table import SuccessTable, load_success_table, paper_table
from grit_cli.taxonomy.feix import CATEGORIES, EXCLUDED_IDS, GRIT_TYPES, FeixType, lookup


@dataclasses.dataclass(frozen=True)
class PlanOptions:
    """Options of `grit plan` (config keys; CLI flags of the same names override them)."""

    images: tuple[Path, ...] = ()
    """RGB images of the scene; several give one plans.json. Beside each, <stem>.depth.png|npy and
    <stem>.camera.json are used when present."""
    depth: Path | None = None
    """Depth image of a single --image: .npy in meters, or a 16-bit PNG scaled by depth_scale."""
    depth_scale: float = positive(0.001)
    """Meters per unit of an integer depth image (0.001: millimeters)."""
    camera: Path | None = None
    """Camera JSON: fx, fy, cx, cy (or K), optionally world_to_camera or camera_to_world (4x4,
    OpenCV axes)."""
    intrinsics: tuple[float, ...] = ()
    """Pinhole intrinsics fx,fy,cx,cy in pixels (default: a 60° horizontal field of view)."""
    extrinsics: Path | None = None
    """world->camera 4x4 (OpenCV: +z forward, +y down) as .json, .npy or text; world +z is up."""
    object_pixel: tuple[float, ...] = ()
    """u,v of a pixel on the object (default: the object nearest the image centre)."""
    object_position: tuple[float, ...] = signed(())
    """x,y,z of the object in the world, meters (overrides what depth or the default view give)."""
    mesh: Path | None = None
    """A mesh of the object (its own frame, z up): geometry for the offline planner and prompt."""
    mesh_dir: Path | None = None
    """Plan for every mesh in this folder (categories from a manifest.json beside them) -> plans.json."""
    objects: str | None = None
    """Plan for every object of this object set (name under objects/ or a folder) -> plans.json."""
    category: str | None = None
    """Object category (fruit_vegetable, household_utensil_tool, packed_goods_drink_bread);
    default: from the set's manifest, else inferred from the geometry."""
    task: str = "pick up the object"
    """What the grasp is for, e.g. "pick up the sponge to squeeze it"."""
    backend: Literal["auto", "gemini", "openai", "offline"] = "auto"
    """auto: openai if --base-url is given, else gemini if a Gemini key is configured, else openai if
    an OpenAI key is, else offline."""
    model: str | None = None
    """Model name (default: gemini-3-pro-preview, gpt-4o)."""
    base_url: str | None = None
    """Endpoint of the API (an OpenAI-compatible server such as vLLM or Ollama: http://host:8000/v1)."""
    api_key_file: Path | None = None
    """File holding the key (TOML with gemini_api_key / openai_api_key, or the bare key); default: the
    environment (GEMINI_API_KEY, GOOGLE_API_KEY, OPENAI_API_KEY), then $GRIT_KEYS or
    ~/.config/grit/keys.toml."""
    fallback: Literal["none", "offline"] = "none"
    """What to do when the VLM gives no valid answer after all attempts: fail, or plan offline."""
    attempts: int = positive(3)
    """VLM calls per input before giving up (timeouts, rate limits, malformed or refused answers)."""
    backoff_s: float = 2.0
    """Wait before the second attempt; doubles after each failure (a Retry-After header wins)."""
    max_backoff_s: float = 30.0
    """Longest wait between attempts."""
    timeout_s: float = positive(60.0)
    """Timeout of one VLM request, seconds."""
    temperature: float | None = None
    """Sampling temperature of the VLM (default: the server's)."""
    taxonomy_set: tuple[str, ...] = ()
    """Grasp types to choose from, by name, slug or Feix id (default: GRIT's 30)."""
    success_table: Path | None = None
    """Category x taxonomy success table (from grit eval --taxonomy all; JSON or CSV); default: the
    paper's Table I."""
    azimuths: int = positive(8)
    """Candidate approach directions around the object (360°/n apart), per elevation."""
    elevations_deg: tuple[float, ...] = signed((45.0,))
    """Elevations of the side candidates above the table, degrees."""
    top_rolls_deg: tuple[float, ...] = signed((0.0, 90.0))
    """Rolls of the top-down candidates about the approach, degrees (empty: no top-down candidate)."""
    standoff_m: float = positive(0.12)
    """Distance from the object centre at which candidate axes are drawn (at least half the object + 4 cm)."""
    axis_length_m: float = positive(0.05)
    """Length of the drawn candidate axes, meters."""
    out: Path | None = None
    """Output folder (default: plans/<first image or set name>)."""


@dataclasses.dataclass
class PlanResult:
    """What run_plan produced."""

    out: Path
    plans: dict[str, dict[str, Any]]
    skipped: bool

    def summary(self) -> dict[str, Any]:
        return {
            "out": str(self.out),
            "skipped": self.skipped,
            "plans": {
                k: {
                    "taxonomy": p["taxonomy"]["name"],
                    "taxonomy_id": p["taxonomy"]["id"],
                    "candidate": p["candidate"],
                    "approach": p["approach"],
                    "wrist_quat_wxyz": p["wrist_quat_wxyz"],
                    "backend": p["backend"],
                    "category": p.get("category"),
                }
                for k, p in self.plans.items()
            },
        }


class _Exhausted(Exception):
    """No valid answer: `kind` is the BackendError kind of a permanent failure, else None."""

    def __init__(self, reason: str, kind: str | None, failures: list[str]):
        super().__init__(reason)
        self.reason, self.kind, self.failures = reason, kind, failures


# ----------------------------------------------------------------------------- choices


def allowed_types(names: tuple[str, ...]) -> list[FeixType]:
    """The grasp types a planner may choose from (GRIT's 30 by default)."""
    if not names:
        return list(GRIT_TYPES)
    out = []
    for n in names:
        t = lookup(n)
        if t.id in EXCLUDED_IDS:
            raise GritError(f"grasp type '{t.name}' is not one of GRIT's 30 (it has no template): remove it")
        if t not in out:
            out.append(t)
    return out


def resolve_backend(opts: PlanOptions) -> tuple[str, str, str | None]:
    """(backend, model, key) after 'auto' and the defaults; the key is never logged."""
    name = opts.backend
    gemini_key = find_key("gemini", opts.api_key_file) if name in ("auto", "gemini") else None
    openai_key = find_key("openai", opts.api_key_file) if name in ("auto", "openai") else None
    if name == "auto":
        if opts.base_url:
            name = "openai"  # a --base-url means an OpenAI-compatible server
        elif gemini_key:
            name = "gemini"
        elif openai_key:
            name = "openai"
        else:
            name = "offline"
            console.log(
                "no VLM key configured (GEMINI_API_KEY, OPENAI_API_KEY or a key file): planning offline"
            )
    if name == "gemini" and not gemini_key:
        raise GritError(
            "--backend gemini needs a key: set GEMINI_API_KEY (or GOOGLE_API_KEY), or pass --api-key-file"
        )
    if name == "openai" and not openai_key and not opts.base_url:
        raise GritError("--backend openai needs OPENAI_API_KEY (or --api-key-file), or a local --base-url")
    key = gemini_key if name == "gemini" else openai_key if name == "openai" else None
    return name, opts.model or DEFAULT_MODELS[name], key


def make_vlm(name: str, model: str, key: str | None, opts: PlanOptions):
    if name == "gemini":
        from grit_cli.plan.backends.gemini import GeminiBackend

        return GeminiBackend(key, model, opts.base_url, opts.timeout_s, opts.temperature)
    from grit_cli.plan.backends.openai_compat import OpenAICompatBackend

    return OpenAICompatBackend(key, model, opts.base_url, opts.timeout_s, opts.temperature)


def ask_with_retries(
    vlm,
    prompt: str,
    image_png: bytes | None,
    types: list[FeixType],
    n_candidates: int,
    opts: PlanOptions,
    redact: Callable[[str], str],
    sleep: Callable[[float], None] = time.sleep,
) -> tuple[Answer, int]:
    """A validated answer and the attempt that gave it, or _Exhausted after `opts.attempts` tries."""
    schema = answer_schema(types, n_candidates)
    failures: list[str] = []
    for attempt in range(1, max(1, opts.attempts) + 1):
        retry_after = None
        try:
            raw = vlm.ask(SYSTEM, prompt, image_png, schema)
            return parse_answer(redact(raw), types, n_candidates), attempt
        except BackendError as e:
            failures.append(redact(e.message))
            if not e.retryable:
                raise _Exhausted(failures[-1], e.kind, failures) from None
            retry_after = e.retry_after
        except AnswerInvalid as e:
            failures.append(redact(f"{e.kind.replace('_', ' ')}: {e.reason}"))
        if attempt < opts.attempts:
            wait = opts.backoff_s * 2 ** (attempt - 1) if retry_after is None else retry_after
            wait = min(max(wait, 0.0), opts.max_backoff_s)
            console.log(
                f"{vlm.name}: {failures[-1]}; retrying in {wait:.1f} s ({attempt + 1}/{opts.attempts})"
            )
            sleep(wait)
    raise _Exhausted(failures[-1], None, failures)


# ----------------------------------------------------------------------------- one input


def _category(scene: Scene, opts: PlanOptions) -> tuple[str | None, str | None, str | None]:
    """(category, source, reason)."""
    if opts.category:
        return opts.category, "given", None
    if scene.input.category:
        return scene.input.category, scene.input.category_source, None
    if scene.geometry is not None:
        cat, why = infer_category(scene.geometry)
        return cat, "geometry", why
    return None, None, None


def plan_one(
    scene: Scene,
    opts: PlanOptions,
    types: list[FeixType],
    offline: OfflineBackend,
    vlm,
    redact: Callable[[str], str],
    annotated_name: str | None,
) -> dict[str, Any]:
    """The plan of one prepared scene."""
    category, cat_source, cat_why = _category(scene, opts)
    cam_center = scene.camera.center_world if scene.camera is not None else None
    attempts, fallback, prompt_hash = 0, None, None
    answer = None
    if vlm is not None:
        c2w = scene.camera.camera_to_world if scene.camera is not None else None
        shown = category if cat_source in ("given", "manifest", "object set") else None
        prompt = build_prompt(
            opts.task, types, scene.candidates, c2w, scene.geometry, shown, scene.annotated is not None
        )
        prompt_hash = hashlib.sha256(prompt.encode()).hexdigest()
        image = png_bytes(scene.annotated) if scene.annotated is not None else None
        try:
            answer, attempts = ask_with_retries(
                vlm, prompt, image, types, len(scene.candidates), opts, redact
            )
        except _Exhausted as e:
            attempts = len(e.failures)
            what = f"{vlm.name} ({vlm.model}) gave no valid plan for {scene.input.name}"
            if opts.fallback != "offline":
                if e.kind in ("auth", "not_found"):  # fixable by the user: the key, --model or --base-url
                    raise GritError(f"{what}: {e.reason}") from None
                tries = f"after {attempts} attempt{'s' if attempts > 1 else ''}"
                raise WorkFailed(
                    f"{what} {tries} (last: {e.reason}); retry later or pass --fallback offline"
                ) from None
            console.warn(f"{what} (last: {e.reason}): falling back to the offline planner")
            fallback = {"from": vlm.name, "model": vlm.model, "reason": e.reason, "failures": e.failures}
    backend, model = (vlm.name, vlm.model) if answer is not None else (offline.name, offline.model)
    if answer is None:
        answer = offline.choose(opts.task, types, scene.candidates, scene.geometry, category, cam_center)
    cand = scene.candidates[answer.candidate]
    return make_plan(
        taxonomy=answer.taxonomy,
        candidate=cand,
        backend=backend,
        model=model,
        rationale=redact(answer.rationale),
        raw=redact(answer.raw),
        task=opts.task,
        image=str(scene.input.image) if scene.input.image is not None else None,
        name=scene.input.name,
        category=category,
        category_source=cat_source,
        category_reason=cat_why,
        object=scene.geometry.to_json() if scene.geometry is not None else None,
        object_position=[round(float(x), 6) for x in scene.center],
        mesh=str(scene.input.mesh) if scene.input.mesh is not None else None,
        frame=scene.frame,
        camera=scene.camera.to_json() if scene.camera is not None else None,
        candidates=[c.to_json() for c in scene.candidates],
        annotated_image=annotated_name,
        attempts=attempts,
        fallback=fallback,
        prompt_sha256=prompt_hash,
        success_table=offline.table.source if backend == "offline" else None,
        allowed_taxonomies=[t.id for t in types],
    )


# ----------------------------------------------------------------------------- the stage


def gather_inputs(opts: PlanOptions) -> tuple[list[plan_inputs.PlanInput], list[Path], str]:
    """The inputs, the input files to hash, and a default name for the output folder."""
    modes = [bool(opts.images), opts.mesh_dir is not None, opts.objects is not None]
    if sum(modes) > 1:
        raise GritError(
            "give images (--image), a mesh folder (--mesh-dir) or an object set (--objects), not several"
        )
    if opts.images:
        inputs = plan_inputs.image_inputs(tuple(opts.images), opts.depth, opts.mesh)
        name = inputs[0].name
    elif opts.mesh_dir is not None:
        inputs, name = plan_inputs.mesh_dir_inputs(opts.mesh_dir), Path(opts.mesh_dir).name
    elif opts.objects is not None:
        set_dir = plan_inputs.resolve_object_set(opts.objects)
        inputs, name = plan_inputs.object_set_inputs(set_dir), set_dir.name
        return inputs, [set_dir], name
    elif opts.mesh is not None:
        if not Path(opts.mesh).exists():
            raise GritError(f"mesh {opts.mesh} does not exist: check --mesh")
        inputs, name = (
            [plan_inputs.PlanInput(name=Path(opts.mesh).stem, mesh=Path(opts.mesh))],
            Path(opts.mesh).stem,
        )
    else:
        raise GritError("nothing to plan for: give --image (RGB), --mesh, --mesh-dir or --objects")
    if opts.depth is not None and not opts.images:
        raise GritError("--depth goes with an --image: pass the colour image too")
    files = [f for i in inputs for f in i.files()]
    return inputs, files, name


def _check_options(opts: PlanOptions) -> None:
    if opts.backend not in ("auto", "gemini", "openai", "offline"):
        raise GritError(f"unknown backend '{opts.backend}': use auto, gemini, openai or offline")
    if opts.fallback not in ("none", "offline"):
        raise GritError(f"unknown fallback '{opts.fallback}': use none or offline")
    if opts.category is not None and opts.category not in CATEGORIES:
        raise GritError(f"unknown category '{opts.category}': use one of {', '.join(CATEGORIES)}")
    if opts.attempts < 1:
        raise GritError("attempts must be at least 1")
    if not opts.task.strip():
        raise GritError("--task is empty: say what the grasp is for, e.g. 'pick up the mug to drink'")


def run_plan(opts: PlanOptions, force: bool = False) -> PlanResult:
    """Plan a grasp for every input of `opts` and write the plan folder."""
    _check_options(opts)
    types = allowed_types(tuple(opts.taxonomy_set))
    inputs, files, default_name = gather_inputs(opts)
    table: SuccessTable = load_success_table(opts.success_table) if opts.success_table else paper_table()
    name, model, key = resolve_backend(opts)
    redact = Redactor([key or ""])
    out = Path(opts.out) if opts.out is not None else Path("plans") / default_name
    if out.exists() and any(out.iterdir()) and not (out / MANIFEST_NAME).exists():
        raise GritError(f"{out} exists and is not a grit plan folder: choose another --out")
    for extra in (opts.camera, opts.extrinsics, opts.success_table, opts.mesh):
        if extra is not None and Path(extra).exists():
            files.append(Path(extra))
    hashes = {str(f): hash_artifact(f) for f in dict.fromkeys(files)}
    config = {**to_dict(opts), "resolved_backend": name, "resolved_model": model}
    if not force and up_to_date(out, PLAN, config, hashes):
        console.log(f"{out} is up to date (same inputs and config): nothing to do (--force redoes it)")
        return PlanResult(out, load_plans(out), skipped=True)
    clean_stale_tmp(out.parent)
    check_replaceable(out, PLAN)

    vlm = make_vlm(name, model, key, opts) if name != "offline" else None
    offline = OfflineBackend(table)
    scene_opts = SceneOptions(**{f.name: getattr(opts, f.name) for f in dataclasses.fields(SceneOptions)})
    plans: dict[str, dict[str, Any]] = {}
    images = {}
    with console.progress(f"planning ({name})", len(inputs)) as advance:
        for inp in inputs:
            scene = build_scene(inp, scene_opts)
            annotated = f"{inp.name}.annotated.png" if scene.annotated is not None else None
            plans[inp.name] = plan_one(scene, opts, types, offline, vlm, redact, annotated)
            if annotated:
                images[annotated] = scene.annotated
            advance(1, f"{inp.name}: {plans[inp.name]['taxonomy']['name']}")
    with atomic_dir(out, PLAN) as tmp:
        if len(plans) == 1 and (opts.images or opts.mesh is not None) and opts.mesh_dir is None:
            write_json_atomic(tmp / PLAN_FILE, next(iter(plans.values())))
        else:
            write_json_atomic(tmp / PLANS_FILE, {"schema": PLAN_JSON_SCHEMA, "plans": plans})
        for fname, img in images.items():
            img.save(tmp / fname)
        write_manifest(
            tmp, PLAN, config, hashes, extra={"backend": name, "model": model, "n_plans": len(plans)}
        )
    return PlanResult(out, plans, skipped=False)
