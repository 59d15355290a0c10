"""The offline planner: grasp type from object geometry, the task text and a measured
category x taxonomy success table; wrist pose from the object's shape. No network, deterministic.

score(type) = prior + W_GEOM * geometry_fit + W_TASK * task_fit, where `prior` is the type's
success rate on the object's category (the table from `grit eval --taxonomy all`, else the
paper's Table I); types the table lacks get the mean of measured types of their grasp class
minus UNMEASURED_PENALTY. The geometry and task rules below encode Feix's typical objects and
the paper's findings (thin flat objects defeat wrap grasps; "squeeze" asks for a power grasp,
gentle handling for a precision grasp). They are heuristics: the numbers are hand-set, not learned.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence

import numpy as np

from grit_cli.plan.candidates import Candidate
from grit_cli.plan.geometry import ObjectGeometry, shape_tags
from grit_cli.plan.schema import Answer
from grit_cli.plan.success_table import SuccessTable
from grit_cli.taxonomy.feix import FeixType

W_GEOM = 0.15
W_TASK = 0.15
UNMEASURED_PENALTY = 0.05

# ---------------------------------------------------------------------------- categories


def infer_category(g: ObjectGeometry) -> tuple[str, str]:
    """An object category of the paper's evaluation from shape alone, and the reason."""
    if g.elongation >= 3.0:
        return "household_utensil_tool", f"elongated ({g.elongation:.1f}:1), like a utensil or tool"
    if g.flatness < 0.33:
        return "household_utensil_tool", f"flat ({g.flatness:.2f}), like a plate or a tool"
    if g.concavity >= 0.03:
        return "household_utensil_tool", f"irregular, with concave parts ({g.concavity:.3f})"
    if g.roundness >= 0.95 and g.planarity < 0.35:
        return "fruit_vegetable", f"rounded (roundness {g.roundness:.2f}) without flat faces"
    if g.planarity >= 0.45:
        return (
            "packed_goods_drink_bread",
            f"regular, with flat faces ({g.planarity:.2f}), like a box or a can",
        )
    return "household_utensil_tool", "no distinctive shape"


# ---------------------------------------------------------------------------- geometry fit


# Per type: the width it suits (cm; for palm-opposition types the object's wrap width, else the
# short extent the fingertips pinch), and weights on the shape tags. Widths follow Feix's
# typical objects for an adult-sized hand (the Shadow Hand is about that size).
AFFINITY: dict[int, tuple[tuple[float, float], dict[str, float]]] = {
    1: ((6.0, 11.0), {"cylinder": 0.4, "thin": -0.6, "flat": -0.4, "tiny": -0.5, "large": -0.5}),
    2: (
        (1.5, 4.0),
        {"elongated": 0.4, "cylinder": 0.3, "thin": -0.4, "flat": -0.5, "tiny": -0.5, "large": -0.5},
    ),
    3: ((4.0, 8.0), {"cylinder": 0.4, "thin": -0.6, "flat": -0.4, "tiny": -0.5, "large": -0.5}),
    4: ((2.5, 5.0), {"elongated": 0.3, "cylinder": 0.2, "thin": -0.4, "flat": -0.4, "tiny": -0.5}),
    5: ((1.5, 3.5), {"elongated": 0.4, "thin": -0.3, "flat": -0.3, "tiny": -0.5}),
    6: ((0.5, 6.0), {"thin": 0.4, "flat": 0.3, "elongated": 0.2, "round": -0.3, "large": -0.3}),
    7: ((0.5, 5.0), {"thin": 0.3, "flat": 0.2, "elongated": 0.1, "small": 0.1, "round": -0.3}),
    8: ((0.5, 4.0), {"thin": 0.3, "small": 0.2, "round": -0.3}),
    9: ((0.2, 3.0), {"thin": 0.4, "flat": 0.2, "small": 0.2, "round": -0.3}),
    10: ((5.0, 12.0), {"disk": 0.5, "thin": -0.3, "tiny": -0.5, "large": -0.3}),
    11: (
        (5.0, 11.0),
        {"round": 0.6, "elongated": -0.4, "flat": -0.4, "thin": -0.5, "tiny": -0.5, "large": -0.5},
    ),
    12: ((4.0, 10.0), {"disk": 0.5, "small": 0.1, "large": -0.3}),
    13: ((3.0, 8.0), {"round": 0.5, "small": 0.2, "elongated": -0.3}),
    14: ((1.5, 5.0), {"small": 0.4, "tiny": 0.1, "elongated": -0.2}),
    15: ((1.0, 4.0), {"elongated": 0.1, "round": -0.3, "boxy": -0.2}),
    16: ((0.2, 2.5), {"thin": 0.4, "flat": 0.2, "small": 0.2, "round": -0.3}),
    17: ((1.0, 3.0), {"elongated": 0.4, "thin": 0.2, "round": -0.4}),
    18: ((1.0, 6.0), {"flat": 0.4, "thin": 0.2, "round": -0.3}),
    22: ((0.3, 3.0), {"flat": 0.4, "thin": 0.3, "round": -0.3}),
    23: ((0.5, 2.0), {"tiny": 0.3, "thin": 0.2, "elongated": 0.1, "large": -0.5}),
    24: ((0.2, 2.0), {"tiny": 0.6, "small": 0.2, "thin": 0.2}),
    25: ((1.0, 3.0), {"small": 0.3, "elongated": 0.1}),
    26: ((4.0, 8.0), {"round": 0.4, "small": 0.2, "large": -0.3}),
    27: ((2.0, 6.0), {"small": 0.3, "round": 0.2}),
    28: ((3.0, 6.0), {"round": 0.3, "small": 0.3}),
    29: ((0.5, 2.0), {"elongated": 0.3, "thin": 0.3}),
    30: ((0.5, 4.0), {"flat": 0.4, "large": 0.2}),
    31: ((2.0, 5.0), {"cylinder": 0.2, "small": 0.2}),
    32: ((0.5, 3.0), {"elongated": 0.3, "thin": 0.2}),
    33: ((0.2, 2.0), {"tiny": 0.5, "thin": 0.2}),
}


def width_fit(width_m: float, lo_cm: float, hi_cm: float) -> float:
    """1 inside the type's width range, falling off with the log-ratio outside it."""
    w = max(width_m * 100, 1e-3)
    off = np.log(lo_cm / w) if w < lo_cm else np.log(w / hi_cm) if w > hi_cm else 0.0
    return float(np.exp(-((off / 0.35) ** 2)))


def geometry_fit(t: FeixType, g: ObjectGeometry, tags: dict[str, float]) -> tuple[float, str]:
    """How well the type suits the shape, in -1..1, and the main reason."""
    (lo, hi), weights = AFFINITY.get(t.id, ((1.0, 8.0), {}))
    width = g.wrap_width if t.opposition == "palm" else g.closing_width
    wf = width_fit(width, lo, hi)
    contrib = {k: w * tags.get(k, 0.0) for k, w in weights.items()}
    score = float(np.clip(0.5 * (2 * wf - 1) + sum(contrib.values()), -1.0, 1.0))
    notes = [f"width {width * 100:.1f} cm {'in' if wf > 0.99 else 'outside'} {lo:g}-{hi:g} cm"]
    notes += [
        f"{k} {v:+.2f}" for k, v in sorted(contrib.items(), key=lambda kv: -abs(kv[1])) if abs(v) >= 0.05
    ]
    return score, ", ".join(notes[:3])


# ---------------------------------------------------------------------------- task text

# Word stems (matched at a word start) that ask for force or for care.
_POWER = (
    "squeez",
    "crush",
    "firm",
    "tight",
    "strong",
    "hard",
    "wring",
    "shake",
    "heavy",
    "hammer",
    "pound",
    "pour",
    "twist",
    "unscrew",
    "wrench",
    "force",
    "press",
    "carry",
    "swing",
)
_PRECISION = (
    "gentl",
    "careful",
    "delicate",
    "light",
    "pinch",
    "fingertip",
    "precis",
    "fragile",
    "place",
    "hand over",
    "hand it",
    "inspect",
    "thread",
    "pick out",
    "rotate",
)
_TOOL_USE = re.compile(
    r"\buse (it|them|this|that|the \w+) (to|for)\b|\b(hammer|screw|drill|cut|stir|scoop|spread|brush|saw)\w*"
)
_NEGATION = re.compile(r"\b(not|without|don't|do not|never|no|avoid|avoiding)\b(\W+\w+){0,2}\W*$")
_TOOL_TYPES = {2: 0.6, 4: 0.6, 5: 0.5, 17: 0.8}


def task_fit(task: str, types: Sequence[FeixType]) -> tuple[dict[int, float], list[str]]:
    """Per type id, how well the task text asks for it (-1..1), and the cues found."""
    text = " " + task.lower() + " "
    cls = {"power": 0.0, "intermediate": 0.0, "precision": 0.0}
    cues: list[str] = []

    def hits(stems):
        for stem in stems:
            for m in re.finditer(rf"\b{re.escape(stem)}\w*", text):
                yield m.group(0), bool(_NEGATION.search(text[: m.start()]))

    for w, neg in hits(_POWER):
        if neg:  # "without squeezing" asks for care, not force
            cls["precision"] += 1
            cues.append(f"not '{w}' -> precision")
        else:
            cls["power"] += 1
            cls["precision"] -= 0.5
            cues.append(f"'{w}' -> power")
    for w, neg in hits(_PRECISION):
        if not neg:
            cls["precision"] += 1
            cls["power"] -= 0.5
            cues.append(f"'{w}' -> precision")
    out = {t.id: float(np.clip(cls[t.grasp_class], -1, 1)) for t in types}
    if cls["precision"] > 0:  # intermediate (side-opposition) grasps share some of precision's care
        for t in types:
            if t.grasp_class == "intermediate":
                out[t.id] = max(out[t.id], 0.3)
    if _TOOL_USE.search(text):
        cues.append("tool use -> handle grasps")
        for t in types:
            if t.id in _TOOL_TYPES:
                out[t.id] = min(1.0, out[t.id] + _TOOL_TYPES[t.id])
    named = [
        t
        for t in types  # the task names a type explicitly ("with a tripod grasp")
        if re.search(rf"\b({re.escape(t.name.lower())}|{re.escape(t.slug)})\b", text)
    ]
    for t in named:
        if not any(u is not t and t.name in u.name for u in named):  # "lateral tripod" is not "lateral"
            out[t.id] = 2.0  # beyond any cue: the user asked for it
            cues.append(f"names '{t.name}'")
    return out, cues


# ---------------------------------------------------------------------------- wrist pose


def candidate_fit(c: Candidate, t: FeixType, g: ObjectGeometry | None, task: str, camera_center) -> float:
    """How well a candidate wrist pose suits the type on this object (higher is better)."""
    score = 0.0
    top = c.elevation_deg >= 89.9
    text = task.lower()
    if re.search(r"\b(from )?(above|the top|top-down|overhead)\b", text):
        score += 1.0 if top else 0.0
    if re.search(r"\bfrom the side\b|\bsideways\b", text):
        score += 1.0 if c.elevation_deg < 60 else 0.0
    if g is not None:
        tall = float(np.clip(g.height / max(g.footprint[0], 1e-3) - 1.0, -1.0, 1.0))  # >0 tall, <0 flat
        score += 0.5 * (tall if not top else -tall)
        long_axis = g.axes[:, 0]
        y = c.rotation[:, 1]
        if g.elongation >= 1.5 and t.opposition in ("palm", "pad"):
            # The object should lie across the palm (along the hand's y), so the fingers close around it.
            score += 0.5 * abs(float(y @ long_axis)) - 0.3 * abs(float(c.approach @ long_axis))
    if camera_center is not None and g is not None:
        to_cam = np.asarray(camera_center) - g.center
        to_cam /= max(np.linalg.norm(to_cam), 1e-9)
        score += 0.01 * float(-c.approach @ to_cam)  # a tie-break toward the camera's side of the object
    return score


# ---------------------------------------------------------------------------- the backend


class OfflineBackend:
    """Choose a grasp type and candidate from geometry, task text and the success table."""

    name = "offline"

    def __init__(self, table: SuccessTable, model: str = "grit-offline-1"):
        self.table = table
        self.model = model

    def prior(self, t: FeixType, category: str | None, types: Sequence[FeixType]) -> tuple[float, bool]:
        """Success prior of a type on a category, and whether it was measured."""
        r = self.table.rate(t.slug, category)
        if r is not None:
            return r, True
        same = [self.table.rate(u.slug, category) for u in types if u.grasp_class == t.grasp_class]
        same = [x for x in same if x is not None]
        if not same:
            same = [x for x in (self.table.rate(u.slug, category) for u in types) if x is not None] or [0.5]
        return float(np.mean(same)) - UNMEASURED_PENALTY, False

    def choose(
        self,
        task: str,
        types: Sequence[FeixType],
        candidates: Sequence[Candidate],
        geometry: ObjectGeometry | None,
        category: str | None,
        camera_center=None,
    ) -> Answer:
        """The best-scoring type and candidate; `raw` holds the full score table as JSON."""
        tags = shape_tags(geometry) if geometry is not None else {}
        tfit, cues = task_fit(task, types)
        rows = []
        for t in types:
            p, measured = self.prior(t, category, types)
            gf, why = geometry_fit(t, geometry, tags) if geometry is not None else (0.0, "no geometry")
            score = p + W_GEOM * gf + W_TASK * tfit[t.id]
            rows.append(
                {
                    "id": t.id,
                    "slug": t.slug,
                    "score": round(score, 4),
                    "prior": round(p, 4),
                    "measured": measured,
                    "geometry": round(gf, 3),
                    "task": round(tfit[t.id], 3),
                    "why": why,
                }
            )
        rows.sort(key=lambda r: (-r["score"], r["id"]))
        best = next(t for t in types if t.id == rows[0]["id"])
        cfits = [candidate_fit(c, best, geometry, task, camera_center) for c in candidates]
        ci = int(np.argmax(cfits))  # first of the best on ties
        top = rows[0]
        rationale = (
            f"{best.name} ({best.grasp_class}): success prior {top['prior']:.2f} on "
            f"{category or 'all categories'}{'' if top['measured'] else ' (unmeasured: class mean)'}, "
            f"geometry {top['geometry']:+.2f} ({top['why']}), task {top['task']:+.2f}"
            + (f" ({'; '.join(cues[:3])})" if cues else "")
            + f"; candidate {ci} fits best ({cfits[ci]:+.2f})."
        )
        raw = json.dumps(
            {
                "taxonomy_id": best.id,
                "candidate": ci,
                "category": category,
                "table": self.table.source,
                "shape_tags": {k: round(v, 3) for k, v in tags.items()},
                "task_cues": cues,
                "scores": rows[:8],
                "candidate_scores": [round(x, 3) for x in cfits],
            }
        )
        return Answer(best, ci, rationale, raw)
