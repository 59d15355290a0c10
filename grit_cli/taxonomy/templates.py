"""Grasp templates tau = {q_ref, b, p, n} (paper: Decoupling Grasp Generation and Control).

A template is made from a definition (q_ref by actuator key and the engaged links) by forward
kinematics: p and n are the fingerpad sites of the engaged links at q_ref, in the hand frame (the
"wrist" site, see grit_cli/hands/description.py), zeros where b = 0. One JSON file per template in
taxonomies/<hand>/ (layout in grit_cli/artifacts.py, TEMPLATE_JSON_SCHEMA); readers apply the rules
of `problems` to what they load and fail with one sentence naming the file and the fix.
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grit_cli import paths
from grit_cli.artifacts import TEMPLATE_JSON_SCHEMA, read_json
from grit_cli.errors import GritError
from grit_cli.hands import DEFAULT_HAND, HandDescription, load_hand
from grit_cli.taxonomy import feix

SCHEMA = TEMPLATE_JSON_SCHEMA
FRAME = "site 'wrist' of the floating hand: +z out of the palm, +x towards the fingertips, y = z x x"
CLASSES = ("power", "intermediate", "precision")
OPPOSITIONS = ("palm", "pad", "side")
THUMBS = ("abducted", "adducted")
P_DECIMALS = 6  # 1 micrometre
Q_DECIMALS = 4
FK_TOLERANCE = 5e-4  # m: p must be the pad site at q_ref within this
NORMAL_TOLERANCE = 0.02  # 1 - cos(angle) between n and the pad normal at q_ref (about 11 degrees)
MAX_SELF_PENETRATION = 1e-3  # m between two hand geoms at q_ref
# Pad opposition: the thumb pad's normal and the mean of the opposing finger pads' normals must point
# within acos(0.3) = 73 degrees of the line to the other side; no opposing pad may face away.
THUMB_FACING = 0.3


@dataclasses.dataclass(frozen=True, eq=False)
class Template:
    """One grasp template for one hand; arrays are in the hand's actuator and link order."""

    hand: str
    feix_id: int | None  # None for a custom grasp that is not a variant of a Feix type
    name: str
    slug: str
    grasp_class: str  # power / intermediate / precision
    opposition: str  # palm / pad / side
    thumb: str  # abducted / adducted
    vf2: tuple[int, ...]  # digits opposing VF1 (1 thumb ... 5 little)
    q_ref: np.ndarray  # (D,) actuator space, the units of q = data.actuator_length
    b: np.ndarray  # (L,) bool, engaged links
    p: np.ndarray  # (L, 3) contact points in the hand frame, zeros where b = 0
    n: np.ndarray  # (L, 3) outward pad normals in the hand frame, zeros where b = 0
    finger_group: str  # "2-3" or "4-5" digits engaged, derived from b
    description: str = ""
    custom: bool = False
    path: Path | None = None  # the file it was read from

    @property
    def vf1(self) -> tuple[int, ...]:
        """The palm (0) in palm opposition, else the thumb (1)."""
        return (0,) if self.opposition == "palm" else (1,)

    def to_json(self, hand: HandDescription) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "hand": self.hand,
            "feix_id": self.feix_id,
            "name": self.name,
            "slug": self.slug,
            "custom": self.custom,
            "class": self.grasp_class,
            "opposition": self.opposition,
            "thumb": self.thumb,
            "virtual_fingers": {"vf1": list(self.vf1), "vf2": list(self.vf2)},
            "finger_group": self.finger_group,
            "description": self.description,
            "frame": FRAME,
            "actuators": list(hand.actuator_keys),
            "q_ref": [round(float(x), Q_DECIMALS) for x in self.q_ref],
            "links": list(hand.link_keys),
            "b": [int(x) for x in self.b],
            "p": [[round(float(x), P_DECIMALS) + 0.0 for x in row] for row in self.p],
            "n": [[round(float(x), P_DECIMALS) + 0.0 for x in row] for row in self.n],
        }


@dataclasses.dataclass(frozen=True)
class GraspDefinition:
    """What a person authors: q_ref by actuator key, the engaged links, and (custom) the metadata."""

    feix_id: int | None
    q: Mapping[str, float]  # actuator key -> value; actuators not named are 0
    engaged: tuple[str, ...]  # link keys with b = 1
    description: str = ""
    name: str | None = None  # custom grasps: their own name (and optionally their own metadata)
    grasp_class: str | None = None
    opposition: str | None = None
    thumb: str | None = None
    vf2: tuple[int, ...] | None = None
    custom: bool = False  # a user's grasp: needs its own name, may take metadata from a Feix id


def slugify(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def finger_group(hand: HandDescription, b: Sequence[bool]) -> str:
    """'2-3' or '4-5': how many digits (thumb included) have an engaged link."""
    digits = {d for d, on in zip(hand.link_digit, b, strict=True) if on and d > 0}
    return "2-3" if len(digits) <= 3 else "4-5"


def build(hand: HandDescription, d: GraspDefinition, where: str = "") -> Template:
    """Make a template from a definition: q_ref, b, and p, n by forward kinematics at q_ref."""
    import mujoco

    where = where or f"template {d.name or d.feix_id}"
    meta = _metadata(d, where)
    q = hand.q_from_keys(dict(d.q), where)
    b = np.zeros(hand.L, dtype=bool)
    for k in d.engaged:
        try:
            b[hand.link_index(k)] = True
        except GritError as e:
            raise GritError(f"{where}: {e.message}") from None
    model = hand.model()
    data = mujoco.MjData(model)
    hand.set_q(model, data, q)
    p, n = hand.pad_frames(model, data)
    p[~b] = 0.0
    n[~b] = 0.0
    return Template(
        hand=hand.name,
        q_ref=q,
        b=b,
        p=p,
        n=n,
        finger_group=finger_group(hand, b),
        description=d.description,
        **meta,
    )


def _metadata(d: GraspDefinition, where: str) -> dict[str, Any]:
    base = feix.BY_ID.get(d.feix_id) if d.feix_id is not None else None
    if d.feix_id is not None and base is None:
        raise GritError(f"{where}: there is no Feix grasp type {d.feix_id} (ids are 1-33)")
    custom = d.custom
    if not custom and base is None:
        raise GritError(f"{where}: a package definition needs a Feix id")
    name = d.name if custom else base.name
    fields = {
        "grasp_class": d.grasp_class or (base.grasp_class if base else None),
        "opposition": d.opposition or (base.opposition if base else None),
        "thumb": d.thumb or (base.thumb if base else None),
        "vf2": tuple(d.vf2) if d.vf2 is not None else (base.vf2 if base else None),
    }
    missing = [k for k, v in {"name": name, **fields}.items() if v is None]
    if missing:
        raise GritError(f"{where}: needs {', '.join(missing)} (or based_on, a Feix id to take them from)")
    slug = paths.check_name(slugify(name), f"{where}: grasp")
    if custom and slug in feix.BY_SLUG:
        raise GritError(f"{where}: '{name}' is a Feix type's name; give the custom grasp its own name")
    return {"feix_id": d.feix_id, "name": name, "slug": slug, "custom": custom, **fields}


# ----------------------------------------------------------------------------- JSON


def write(t: Template, hand: HandDescription, path: Path) -> None:
    from grit_cli.artifacts import write_text_atomic

    write_text_atomic(path, dumps(t.to_json(hand)))


def dumps(data: dict[str, Any]) -> str:
    """Template JSON for people and diffs: one key per line, each vector (and each row of p, n) on one."""
    lines = []
    for i, (k, v) in enumerate(data.items()):
        if isinstance(v, list) and v and isinstance(v[0], list):
            rows = ",\n    ".join(json.dumps(r) for r in v)
            text = f"[\n    {rows}\n  ]"
        else:
            text = json.dumps(v)
        lines.append(f"  {json.dumps(k)}: {text}" + ("," if i < len(data) - 1 else ""))
    return "{\n" + "\n".join(lines) + "\n}\n"


def read(path: Path, hand: HandDescription) -> Template:
    """Parse one template file (no physics checks; see `validate`)."""
    fix = "run grit templates to rewrite it" if _is_builtin_name(path) else "fix or remove the file"
    if not Path(path).is_file():
        raise GritError(f"template {path} does not exist: run grit templates")
    data = read_json(path, fix, what="a template", schema=SCHEMA)

    def need(key: str, kind: type | tuple[type, ...]):
        if key not in data:
            raise GritError(f"template {path} has no '{key}': {fix}")
        v = data[key]
        if not isinstance(v, kind) or isinstance(v, bool) and bool not in _as_tuple(kind):
            raise GritError(f"template {path}: '{key}' has the wrong type: {fix}")
        return v

    if need("hand", str) != hand.name:
        raise GritError(f"template {path} is for hand '{data['hand']}', not '{hand.name}': move it")
    if list(need("actuators", list)) != list(hand.actuator_keys):
        raise GritError(f"template {path}: its actuators are not those of {hand.name}, in order: {fix}")
    if list(need("links", list)) != list(hand.link_keys):
        raise GritError(f"template {path}: its links are not those of {hand.name}, in order: {fix}")
    vf = need("virtual_fingers", dict)
    arrays = {}
    for key, shape in (("q_ref", (hand.D,)), ("b", (hand.L,)), ("p", (hand.L, 3)), ("n", (hand.L, 3))):
        try:
            a = np.asarray(need(key, list), dtype=float)
        except (TypeError, ValueError):
            raise GritError(f"template {path}: '{key}' must hold numbers only: {fix}") from None
        if a.shape != shape:
            raise GritError(f"template {path}: '{key}' must have shape {shape}, not {a.shape}: {fix}")
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a.ravel()))[0])
            raise GritError(
                f"template {path}: '{key}' holds {a.ravel()[bad]} at entry {bad}, not a finite number: {fix}"
            )
        arrays[key] = a
    if not np.all(np.isin(arrays["b"], (0, 1))):
        raise GritError(f"template {path}: 'b' must hold 0 or 1 per link: {fix}")
    feix_id = data.get("feix_id")
    if feix_id is not None and (not isinstance(feix_id, int) or isinstance(feix_id, bool)):
        raise GritError(f"template {path}: 'feix_id' must be an integer or null: {fix}")
    vf2 = vf.get("vf2")
    if not isinstance(vf2, list) or not all(isinstance(x, int) for x in vf2):
        raise GritError(f"template {path}: 'virtual_fingers.vf2' must be a list of digits 1-5: {fix}")
    return Template(
        hand=hand.name,
        feix_id=feix_id,
        name=need("name", str),
        slug=need("slug", str),
        grasp_class=need("class", str),
        opposition=need("opposition", str),
        thumb=need("thumb", str),
        vf2=tuple(vf2),
        q_ref=arrays["q_ref"],
        b=arrays["b"].astype(bool),
        p=arrays["p"],
        n=arrays["n"],
        finger_group=need("finger_group", str),
        description=str(data.get("description", "")),
        custom=bool(need("custom", bool)),
        path=Path(path),
    )


def _as_tuple(kind) -> tuple:
    return kind if isinstance(kind, tuple) else (kind,)


def _is_builtin_name(path: Path) -> bool:
    return Path(path).stem in {t.slug for t in feix.GRIT_TYPES}


# ----------------------------------------------------------------------------- rules


def problems(t: Template, hand: HandDescription, model=None, data=None) -> list[str]:
    """Every rule the template breaks, as short phrases (empty when it is valid)."""
    import mujoco

    from grit_cli.hands.kinematics import self_penetration

    out = []
    if t.grasp_class not in CLASSES:
        out.append(f"class '{t.grasp_class}' is not one of {', '.join(CLASSES)}")
    if t.opposition not in OPPOSITIONS:
        out.append(f"opposition '{t.opposition}' is not one of {', '.join(OPPOSITIONS)}")
    if t.thumb not in THUMBS:
        out.append(f"thumb '{t.thumb}' is not one of {', '.join(THUMBS)}")
    if not t.vf2 or not all(1 <= v <= 5 for v in t.vf2):
        out.append("virtual finger VF2 must list digits 1-5")
    if t.slug != slugify(t.name):
        out.append(f"slug '{t.slug}' does not match the name (expected '{slugify(t.name)}')")
    if not t.custom:
        ft = feix.BY_ID.get(t.feix_id) if t.feix_id is not None else None
        if ft is None or t.feix_id in feix.EXCLUDED_IDS:
            out.append(f"feix_id {t.feix_id} is not one of GRIT's 30 Feix types (mark custom grasps custom)")
        elif (ft.name, ft.grasp_class, ft.opposition, ft.thumb, ft.vf2) != (
            t.name,
            t.grasp_class,
            t.opposition,
            t.thumb,
            t.vf2,
        ):
            out.append(f"name, class, opposition, thumb or VF2 differ from Feix type {ft.id} ({ft.name})")
    elif t.slug in feix.BY_SLUG:
        out.append(f"a custom grasp may not take the Feix name '{t.name}'")
    if not t.b.any():
        out.append("no link is engaged (b is all 0)")
    if t.finger_group != finger_group(hand, t.b):
        out.append(f"finger_group '{t.finger_group}' is not the one b implies ({finger_group(hand, t.b)})")
    if model is None:
        model = hand.model()
    lim = hand.q_limits(model)
    for i in np.flatnonzero(~np.isfinite(t.q_ref)):
        out.append(f"q_ref {hand.actuator_keys[i]} = {t.q_ref[i]} is not a finite angle")
    if not np.all(np.isfinite(t.q_ref)):
        return out
    low, high = t.q_ref < lim[:, 0] - 1e-6, t.q_ref > lim[:, 1] + 1e-6
    for i in np.flatnonzero(low | high):
        out.append(f"q_ref {hand.actuator_keys[i]} = {t.q_ref[i]:.4f} is outside [{lim[i, 0]}, {lim[i, 1]}]")
    if np.any(t.p[~t.b] != 0) or np.any(t.n[~t.b] != 0):
        out.append("p and n must be zero on links with b = 0")
    if data is None:
        data = mujoco.MjData(model)
    hand.set_q(model, data, np.clip(t.q_ref, lim[:, 0], lim[:, 1]))
    p, n = hand.pad_frames(model, data)
    for i in np.flatnonzero(t.b):
        k = hand.link_keys[i]
        if np.linalg.norm(t.p[i] - p[i]) > FK_TOLERANCE:
            out.append(f"p of {k} is not its pad centre at q_ref (forward kinematics)")
        if abs(np.linalg.norm(t.n[i]) - 1) > 1e-3 or 1 - t.n[i] @ _unit(n[i]) > NORMAL_TOLERANCE:
            out.append(f"n of {k} is not its unit pad normal at q_ref (forward kinematics)")
    deep = [c for c in self_penetration(hand, model, data) if c[2] > MAX_SELF_PENETRATION]
    for g1, g2, depth in deep[:3]:
        out.append(f"the hand penetrates itself at q_ref ({g1} into {g2} by {depth * 1000:.1f} mm)")
    if t.opposition == "pad":
        out += _pad_opposition_problems(t, hand)
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def opposing_pads(t: Template, hand: HandDescription) -> tuple[int | None, list[int]]:
    """The engaged thumb distal pad and the engaged distal pads of the VF2 fingers (link indices)."""
    distal = {}
    for i, d in enumerate(hand.link_digit):
        if d > 0:
            distal[d] = i  # links are listed proximal to distal, so the last one per digit wins
    thumb = distal.get(1)
    fingers = [distal[d] for d in t.vf2 if d in distal and t.b[distal[d]]]
    return (thumb if thumb is not None and t.b[thumb] else None), fingers


def _pad_opposition_problems(t: Template, hand: HandDescription) -> list[str]:
    """Pad opposition: the thumb pad faces the opposing fingertips' pads, and they face it."""
    thumb, fingers = opposing_pads(t, hand)
    if thumb is None or not fingers:
        return ["a pad-opposition grasp must engage the thumb's and a VF2 finger's distal pads"]
    out = []
    centre = np.mean(t.p[fingers], axis=0)
    if t.n[thumb] @ _unit(centre - t.p[thumb]) < THUMB_FACING:
        out.append("the thumb pad does not face the opposing finger pads")
    facing = [float(t.n[i] @ _unit(t.p[thumb] - t.p[i])) for i in fingers]
    if np.mean(facing) < THUMB_FACING:
        out.append("the opposing finger pads do not face the thumb pad")
    for i, f in zip(fingers, facing, strict=True):
        if f <= 0:
            out.append(f"the {hand.link_keys[i]} pad faces away from the thumb pad")
    return out


def validate(t: Template, hand: HandDescription, model=None, data=None) -> Template:
    """Raise GritError (one sentence naming the file and the fix) if the template breaks a rule."""
    found = problems(t, hand, model, data)
    if found:
        where = f"template {t.path}" if t.path else f"template {t.name}"
        fix = "run grit templates" if t.path and not t.custom else "fix its q_ref or b"
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise GritError(f"{where} is invalid: {found[0]}{more}; {fix}")
    return t


def joint_distance(a: Template, b: Template) -> float:
    """Joint-space distance between two templates' q_ref (radians, Euclidean)."""
    return float(np.linalg.norm(a.q_ref - b.q_ref))


MIN_JOINT_DISTANCE = 0.5  # rad: two templates closer than this in q_ref, with the same b, are duplicates


def near_duplicates(templates: Sequence[Template]) -> list[tuple[str, str, float]]:
    """Pairs of templates whose q_ref are nearly identical while engaging the same links."""
    out = []
    for i, a in enumerate(templates):
        for b in templates[i + 1 :]:
            dq = joint_distance(a, b)
            if dq < MIN_JOINT_DISTANCE and np.array_equal(a.b, b.b):
                out.append((a.slug, b.slug, dq))
    return out


# ----------------------------------------------------------------------------- loading


def folder_for(hand: HandDescription, root: Path | None = None) -> Path:
    return Path(root if root is not None else paths.taxonomies_dir()) / hand.name


def load_templates(
    hand: str | HandDescription = DEFAULT_HAND,
    names: str | Iterable[str | int] = "all",
    folder: Path | None = None,
    check: bool = True,
) -> list[Template]:
    """Templates of a hand from taxonomies/<hand>/ (and user files by path), validated.

    `names` is "all" or a list of slugs, Feix ids, names or paths of template files.
    """
    hand = load_hand(hand) if not isinstance(hand, HandDescription) else hand
    folder = Path(folder) if folder is not None else folder_for(hand)
    files = sorted(folder.glob("*.json")) if folder.is_dir() else []
    files = [f for f in files if f.name != "manifest.json"]
    if not files and (names == "all" or not all(_is_path(n) for n in names)):  # type: ignore[union-attr]
        raise GritError(f"there are no templates in {folder}: run grit templates (or pass --out)")
    available = {}
    for f in files:
        t = read(f, hand)
        available[t.slug] = t
    if names == "all":
        chosen = list(available.values())
    else:
        chosen = [_select(n, available, hand, folder) for n in names]  # type: ignore[union-attr]
    if check:
        import mujoco

        model = hand.model()
        data = mujoco.MjData(model)
        for t in chosen:
            validate(t, hand, model, data)
    return sorted(chosen, key=lambda t: (t.custom, t.feix_id if t.feix_id is not None else 99, t.slug))


def _is_path(n: str | int) -> bool:
    return isinstance(n, str) and n.endswith(".json")


def _select(key: str | int, available: dict[str, Template], hand: HandDescription, folder: Path) -> Template:
    if _is_path(key):
        return read(Path(str(key)), hand)
    text = str(key).strip()
    if text in available:
        return available[text]
    if text.isdigit():
        hits = [t for t in available.values() if t.feix_id == int(text) and not t.custom]
        if hits:
            return hits[0]
    slug = slugify(text)
    if slug in available:
        return available[slug]
    try:
        ft = feix.lookup(text)
    except GritError:
        ft = None
    if ft is not None and ft.slug in available:
        return available[ft.slug]
    import difflib

    close = difflib.get_close_matches(slug, list(available), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise GritError(f"no template '{key}' in {folder}{hint}")
