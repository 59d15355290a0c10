"""The Feix GRASP taxonomy (Feix et al. 2016): the 33 types and the 30 that GRIT uses.

This is the hand-independent description of each type. The hand-specific part of a template
(q_ref, engagement mask b, contact points p and normals n) lives in the per-hand template
definitions. VF2 is the set of digits (1 thumb ... 5 little) opposing the thumb (pad/side
opposition) or the palm (palm opposition).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

GraspClass = Literal["power", "intermediate", "precision"]
Opposition = Literal["palm", "pad", "side"]
Thumb = Literal["abducted", "adducted"]


@dataclasses.dataclass(frozen=True)
class FeixType:
    id: int
    name: str
    grasp_class: GraspClass
    opposition: Opposition
    vf2: tuple[int, ...]
    thumb: Thumb
    typical_object: str

    @property
    def slug(self) -> str:
        """File-name form of the name: 'Prismatic 4 Finger' -> 'prismatic_4_finger'."""
        return self.name.lower().replace(" ", "_").replace("-", "_")


def _t(i, name, c, o, vf2, th, obj=""):
    cls = {"Pw": "power", "Int": "intermediate", "Pr": "precision"}[c]
    lo, hi = (int(x) for x in vf2.split("-")) if "-" in vf2 else (int(vf2), int(vf2))
    return FeixType(
        i, name, cls, o.lower(), tuple(range(lo, hi + 1)), "abducted" if th == "Ab" else "adducted", obj
    )


ALL_TYPES: tuple[FeixType, ...] = (
    _t(1, "Large Diameter", "Pw", "Palm", "2-5", "Ab", "bottle, large can"),
    _t(2, "Small Diameter", "Pw", "Palm", "2-5", "Ab", "handle, bar"),
    _t(3, "Medium Wrap", "Pw", "Palm", "2-5", "Ab", "can, mug body"),
    _t(4, "Adducted Thumb", "Pw", "Palm", "2-5", "Ad", "handle with thumb along it"),
    _t(5, "Light Tool", "Pw", "Palm", "2-5", "Ad", "light tool handle"),
    _t(6, "Prismatic 4 Finger", "Pr", "Pad", "2-5", "Ab", "long thin object, pad-to-pad"),
    _t(7, "Prismatic 3 Finger", "Pr", "Pad", "2-4", "Ab"),
    _t(8, "Prismatic 2 Finger", "Pr", "Pad", "2-3", "Ab"),
    _t(9, "Palmar Pinch", "Pr", "Pad", "2", "Ab", "card, coin (pad-to-pad)"),
    _t(10, "Power Disk", "Pw", "Palm", "2-5", "Ab", "jar lid"),
    _t(11, "Power Sphere", "Pw", "Palm", "2-5", "Ab", "ball, apple"),
    _t(12, "Precision Disk", "Pr", "Pad", "2-5", "Ab", "lid from above"),
    _t(13, "Precision Sphere", "Pr", "Pad", "2-5", "Ab", "ball with fingertips"),
    _t(14, "Tripod", "Pr", "Pad", "2-3", "Ab", "small object with thumb, index, middle"),
    _t(15, "Fixed Hook", "Pw", "Palm", "2-5", "Ad", "bag handle"),
    _t(16, "Lateral", "Int", "Side", "2", "Ad", "key (thumb pad on the side of the index)"),
    _t(17, "Index Finger Extension", "Pw", "Palm", "3-5", "Ad", "knife (index stretched along it)"),
    _t(18, "Extension Type", "Pw", "Pad", "2-4", "Ab", "flat wide object, fingers straight"),
    _t(19, "Distal Type", "Pw", "Pad", "2-5", "Ab", "scissors"),
    _t(20, "Writing Tripod", "Pr", "Side", "3", "Ab", "pen"),
    _t(21, "Tripod Variation", "Int", "Side", "3-4", "Ab", "chopsticks"),
    _t(22, "Parallel Extension", "Pr", "Pad", "2-5", "Ad", "thin plate, fingers straight"),
    _t(23, "Adduction Grip", "Int", "Side", "2-3", "Ab", "held between index and middle"),
    _t(24, "Tip Pinch", "Pr", "Pad", "2", "Ab", "tiny object, tip to tip"),
    _t(25, "Lateral Tripod", "Int", "Side", "3", "Ad"),
    _t(26, "Sphere 4 Finger", "Pw", "Pad", "2-4", "Ab"),
    _t(27, "Quadpod", "Pr", "Pad", "2-4", "Ab"),
    _t(28, "Sphere 3 Finger", "Pw", "Pad", "2-3", "Ab"),
    _t(29, "Stick", "Int", "Side", "2", "Ad"),
    _t(30, "Palmar", "Pw", "Palm", "2-5", "Ad", "flat object on the palm"),
    _t(31, "Ring", "Pw", "Pad", "2", "Ab", "ring between thumb and index"),
    _t(32, "Ventral", "Int", "Side", "2", "Ad"),
    _t(33, "Inferior Pincer", "Pr", "Pad", "2", "Ab"),
)

# GRIT leaves out the three object-specific types (scissors, pen, chopsticks).
EXCLUDED_IDS = (19, 20, 21)
GRIT_TYPES: tuple[FeixType, ...] = tuple(t for t in ALL_TYPES if t.id not in EXCLUDED_IDS)
BY_ID = {t.id: t for t in ALL_TYPES}
BY_SLUG = {t.slug: t for t in ALL_TYPES}

# The 16 types whose success per object category the paper reports (Table I), in its order.
PAPER_TABLE_I = (
    "Large Diameter",
    "Medium Wrap",
    "Small Diameter",
    "Adducted Thumb",
    "Prismatic 4 Finger",
    "Prismatic 3 Finger",
    "Prismatic 2 Finger",
    "Palmar Pinch",
    "Tip Pinch",
    "Power Sphere",
    "Tripod",
    "Lateral",
    "Extension Type",
    "Sphere 4 Finger",
    "Sphere 3 Finger",
    "Ventral",
)
# The paper calls Feix's "Medium Wrap" "Medium Diameter" in its tables.
PAPER_NAMES = {"Medium Wrap": "Medium Diameter"}

# Object categories of the paper's evaluation (RoboCasa subset of Objaverse, and YCB).
CATEGORIES = ("fruit_vegetable", "household_utensil_tool", "packed_goods_drink_bread")


def lookup(key: str | int) -> FeixType:
    """A type by Feix id, slug or name (case-insensitive)."""
    from grit_cli.errors import GritError

    if isinstance(key, int) or (isinstance(key, str) and key.isdigit()):
        t = BY_ID.get(int(key))
        if t is None:
            raise GritError(f"there is no Feix grasp type with id {key} (ids are 1-33)")
        return t
    slug = str(key).strip().lower().replace(" ", "_").replace("-", "_")
    if slug in BY_SLUG:
        return BY_SLUG[slug]
    import difflib

    close = difflib.get_close_matches(slug, list(BY_SLUG), n=1, cutoff=0.5)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise GritError(f"unknown grasp type '{key}'{hint}")
