"""What the VLM is asked: the taxonomy library with short descriptions, the numbered candidate
wrist poses drawn on the image, the task, and the JSON schema of the answer."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from grit_cli.plan.candidates import Candidate, describe
from grit_cli.plan.geometry import ObjectGeometry
from grit_cli.taxonomy.feix import FeixType

# One line per type: how the hand holds, and what it suits (after Feix et al. 2016).
DESCRIPTIONS = {
    1: "fingers and palm wrap fully around a large cylinder (4-10 cm); bottles, large cans",
    2: "fingers wrap tightly around a thin bar or handle (1-4 cm); tool handles, rods",
    3: "palm and fingers wrap a medium cylinder (4-7 cm) with the thumb around it; cans, mug bodies",
    4: "power wrap of a handle with the thumb adducted along it instead of around it",
    5: "light power grip of a slender tool handle, thumb resting along the handle",
    6: "thumb pad opposes four straight fingertips along a long, thin or flat object",
    7: "thumb opposes index, middle and ring fingertips along a thin object",
    8: "thumb opposes index and middle fingertips on a small or thin object",
    9: "pad-to-pad pinch between thumb and index finger; cards, coins, thin edges",
    10: "palm on top of a flat round object with the fingers around its rim; jar lids, pucks",
    11: "whole hand cups a ball-like object, palm in contact; apples, balls, fruit",
    12: "fingertips spread around the rim of a disk, palm off the object; a lid from above",
    13: "fingertips spread around a sphere, palm off the object; delicate round items",
    14: "thumb, index and middle fingertips hold a small object; small parts, berries",
    15: "fingers hooked under a handle, thumb idle; bag handles, pulling",
    16: "thumb pad presses on the side of the index finger; keys, thin flat items",
    17: "power grip with the index finger stretched along the handle; knives, precise pushing",
    18: "fingers straight and together opposing the thumb across a wide flat object",
    22: "straight fingers parallel to a thin plate, thumb beneath it; plates, boards",
    23: "object clamped between the sides of the index and middle fingers; a cigarette, a thin stick",
    24: "tip-to-tip pinch of thumb and index finger; tiny objects, needles, picking from a surface",
    25: "thumb presses a slender object against the side of the middle finger, index on top",
    26: "thumb and three fingers around a sphere with light palm contact",
    27: "thumb and three fingertips hold a small round object precisely",
    28: "thumb and two fingers around a small sphere",
    29: "slender object held between the index and middle finger sides, like a stick",
    30: "flat object lying on the open palm, fingers supporting it",
    31: "thumb and index form a ring around a thin cylinder",
    32: "slender object lying along the palm side of the fingers, held by the thumb",
    33: "thumb and index pads pinch a small object from below and above",
}

SYSTEM = (
    "You are the grasp planner of a robot with a five-fingered dexterous hand. Choose the grasp "
    "type from the given library and the wrist pose from the numbered candidates that best suit "
    "the object in the image and the user's task. Answer with JSON only."
)


def answer_schema(types: Sequence[FeixType], n_candidates: int) -> dict:
    """JSON schema of the answer (strict: every key required, no others)."""
    ids = sorted(t.id for t in types)
    return {
        "type": "object",
        "properties": {
            "taxonomy_id": {
                "type": "integer",
                "description": "Feix id of the chosen grasp type, one of " + ", ".join(map(str, ids)),
            },
            "candidate": {
                "type": "integer",
                "description": f"index of the chosen wrist pose, 0 to {n_candidates - 1}",
            },
            "rationale": {"type": "string", "description": "one or two sentences: why this grasp and pose"},
        },
        "required": ["taxonomy_id", "candidate", "rationale"],
        "additionalProperties": False,
    }


def build_prompt(
    task: str,
    types: Sequence[FeixType],
    candidates: Sequence[Candidate],
    camera_to_world: np.ndarray | None,
    geometry: ObjectGeometry | None = None,
    category: str | None = None,
    with_image: bool = True,
) -> str:
    """The user message that goes with the annotated image."""
    lines = [f'Task: "{task.strip()}"', ""]
    if with_image:
        lines += [
            "The image shows the scene. Each numbered 3D axis drawn on it is a candidate wrist pose: "
            "the blue axis (z) is the palm normal and points from the wrist toward the object (the "
            "approach direction), the red axis (x) points from the wrist toward the fingertips, and "
            "the green axis (y) completes the frame (z cross x).",
        ]
    else:
        lines += ["No image is available; the object is described by its measured geometry below."]
    if geometry is not None:
        lines.append(f"Measured object geometry: {geometry.describe()}.")
    if category:
        lines.append(f"Object category: {category}.")
    lines += ["", "Candidate wrist poses:"]
    lines += [f"  {c.index}: approach {describe(c, camera_to_world)}" for c in candidates]
    lines += ["", "Grasp type library (Feix id: name [class, opposition]: description):"]
    lines += [
        f"  {t.id}: {t.name} [{t.grasp_class}, {t.opposition}]: {DESCRIPTIONS.get(t.id, t.typical_object)}"
        for t in types
    ]
    lines += [
        "",
        "Consider the object's size and shape, the contact area a stable grasp needs, and what the "
        "task asks for (e.g. squeezing needs a power grasp with the palm; gentle or precise handling "
        "a fingertip grasp). Reply with a JSON object with the keys taxonomy_id (one of the ids "
        "above), candidate (one of the candidate numbers) and rationale (a short reason).",
    ]
    return "\n".join(lines)
