"""The Shadow Hand's 30 Feix grasp templates, authored type by type: q_ref and the engaged links.

Each q_ref was posed against an imagined object of the size in its description (a cylinder,
ball, disk, rod or slab placed in the hand frame, or, for pinches, a gap between two pads): the
joints that close on it were fitted by bounded least squares so that the engaged pads touch it and
face it while no link passes through it or through another link, the rest set by hand (folded or
relaxed fingers); each pose was then rendered from six sides and corrected by eye against the Feix
grasp of that name (`grit templates --render sheet.png`; taxonomies/shadow_hand/contact_sheet.png).
p and n are not here: `grit templates` computes them by forward kinematics at q_ref.

q_ref is in actuator space (radians), the order and units of q: TH = thumb (J5 rotation, J4
abduction, J3 hub, J2 middle, J1 distal), FF/MF/RF/LF = index/middle/ring/little (J4 abduction:
negative spreads FF, RF and LF away from the middle finger; J3 knuckle flexion; J0 = J1 + J2, the
tendon-coupled middle and distal flexion), LFJ5 = little-finger metacarpal cupping. Unnamed
actuators are 0.

Engaged links are written compactly: "palm", a finger prefix ("ff") for its three phalanges, or
prefix.parts with p/m/d for proximal/middle/distal ("th.md" = thumb middle and distal).
"""

from __future__ import annotations

from grit_cli.taxonomy.templates import GraspDefinition

_PARTS = {"p": "proximal", "m": "middle", "d": "distal"}


def q(**values: float) -> dict[str, float]:
    return values


def _links(text: str) -> tuple[str, ...]:
    out: list[str] = []
    for tok in text.split():
        if tok == "palm":
            out.append(tok)
            continue
        finger, _, parts = tok.partition(".")
        out += [f"{finger}{_PARTS[c]}" for c in (parts or "pmd")]
    return tuple(out)


def G(feix_id: int, q_ref: dict[str, float], engaged: str, description: str) -> GraspDefinition:
    return GraspDefinition(feix_id=feix_id, q=q_ref, engaged=_links(engaged), description=description)


# one grasp in a few lines: the joint table reads as a table
# fmt: off
DEFINITIONS: tuple[GraspDefinition, ...] = (
    # 1 Large Diameter
    G(1, q(THJ5=-1.04, THJ4=1.22, THJ3=0.2, THJ2=0.55, THJ1=1, FFJ3=1.11, FFJ0=1.23,
           MFJ3=1.16, MFJ0=1.23, RFJ3=1.11, RFJ0=1.23, LFJ3=1, LFJ0=1.21),
      "palm th.md ff mf rf lf",
      "wraps an imagined 80 mm cylinder lying across the palm; the thumb wraps round it the other "
      "way"),
    # 2 Small Diameter
    G(2, q(THJ5=0.12, THJ4=0.82, THJ3=0.1, THJ2=0.27, THJ1=0.87, FFJ3=1.52, FFJ0=2.43,
           MFJ3=1.54, MFJ0=2.34, RFJ3=1.52, RFJ0=2.43, LFJ3=1.28, LFJ0=2.61),
      "palm th.pm ff mf rf lf",
      "a fist round an imagined 25 mm bar across the palm, the thumb closed over the index finger"),
    # 3 Medium Wrap
    G(3, q(THJ5=-1.04, THJ4=0.88, THJ3=-0.2, THJ2=0.65, THJ1=1.06, FFJ3=1.35, FFJ0=1.53,
           MFJ3=1.43, MFJ0=1.48, RFJ3=1.33, RFJ0=1.58, LFJ3=1.16, LFJ0=1.64),
      "palm th.md ff mf rf lf",
      "wraps an imagined 52 mm cylinder (a can) lying across the palm; the thumb wraps round it "
      "opposite"),
    # 4 Adducted Thumb
    G(4, q(THJ5=-0.91, THJ3=-0.2, THJ2=-0.09, THJ1=1.32, FFJ3=1.26, FFJ0=2.05,
           MFJ3=1.48, MFJ0=1.83, RFJ3=1.49, RFJ0=1.81, LFJ3=1.45, LFJ0=1.87),
      "palm th.md ff mf rf lf",
      "wraps an imagined 40 mm handle across the palm; the adducted thumb lies along it"),
    # 5 Light Tool
    G(5, q(THJ5=1.04, THJ4=0.27, THJ3=0.2, THJ2=-0.67, THJ1=0.72, FFJ3=0.98, FFJ0=2.7,
           MFJ3=1.53, MFJ0=2.37, RFJ3=1.57, RFJ0=2.17, LFJ5=0.02, LFJ3=1.5, LFJ0=2.14),
      "palm th.d ff mf rf lf",
      "a loose wrap of an imagined 24 mm handle running diagonally across the palm; the adducted "
      "thumb presses on it"),
    # 6 Prismatic 4 Finger
    G(6, q(THJ5=0.88, THJ4=1.22, THJ3=0.02, THJ2=-0.06, THJ1=-0.26, FFJ3=0.85, FFJ0=0.5,
           MFJ3=0.85, MFJ0=0.5, RFJ3=0.85, RFJ0=0.5, LFJ3=0.85, LFJ0=0.5),
      "th.d ff.d mf.d rf.d lf.d",
      "four fingertips in a row on an imagined 16 mm rod, the thumb pad opposite"),
    # 7 Prismatic 3 Finger
    G(7, q(THJ5=0.86, THJ4=1.15, THJ3=-0.01, THJ2=-0.06, THJ1=-0.26, FFJ3=0.85, FFJ0=0.5,
           MFJ3=0.85, MFJ0=0.5, RFJ3=0.85, RFJ0=0.5, LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d mf.d rf.d",
      "index, middle and ring fingertips on an imagined 14 mm rod, the thumb pad opposite; the "
      "little finger folded"),
    # 8 Prismatic 2 Finger
    G(8, q(THJ5=0.83, THJ4=1.06, THJ3=-0.01, THJ2=-0.07, THJ1=-0.26, FFJ3=0.85, FFJ0=0.5,
           MFJ3=0.85, MFJ0=0.5, RFJ3=1.35, RFJ0=2.3, LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d mf.d",
      "index and middle fingertips on an imagined 12 mm rod, the thumb pad opposite; ring and "
      "little folded"),
    # 9 Palmar Pinch
    G(9, q(THJ5=0.87, THJ4=0.95, THJ3=-0.01, THJ2=-0.15, THJ1=-0.26, FFJ3=0.75, FFJ0=1,
           MFJ3=0.25, MFJ0=0.35, RFJ3=0.25, RFJ0=0.35, LFJ3=0.25, LFJ0=0.35),
      "th.d ff.d",
      "the thumb pad on the index pad across an imagined 4 mm card; the other fingers relaxed and "
      "open"),
    # 10 Power Disk
    G(10, q(THJ5=-0.02, THJ4=0.6, THJ3=-0.2, THJ2=0.53, THJ1=0.81,
           FFJ4=-0.15, FFJ3=0.15, FFJ0=2.6, MFJ4=0.05, MFJ3=0.1, MFJ0=2.41,
           RFJ4=-0.28, RFJ3=0.08, RFJ0=2.36, LFJ4=-0.2, LFJ3=0.1, LFJ0=2.46),
      "palm th.md ff.md mf.md rf.md lf.md",
      "the palm on an imagined 100 mm lid, spread fingers hooked over its rim, the thumb on the rim"),
    # 11 Power Sphere
    G(11, q(THJ5=0.23, THJ4=1.22, THJ3=0.2, THJ2=-0.03, THJ1=0.83,
           FFJ4=-0.34, FFJ3=1.21, FFJ0=1.23, MFJ4=-0.34, MFJ3=1.03, MFJ0=1.31,
           RFJ4=-0.28, RFJ3=0.95, RFJ0=1.35, LFJ5=0.2, LFJ4=-0.34, LFJ3=0.88, LFJ0=1.45),
      "palm th.md ff mf rf lf",
      "palm and spread fingers round an imagined 74 mm ball, the thumb opposite"),
    # 12 Precision Disk
    G(12, q(THJ5=-0.15, THJ4=1.05, THJ2=0.45, THJ1=0.02, FFJ4=-0.33, FFJ3=0.84, FFJ0=0.05,
           MFJ4=-0.02, MFJ3=0.62, MFJ0=0.39, RFJ4=-0.24, RFJ3=0.63, RFJ0=0.4,
           LFJ4=-0.33, LFJ3=0.56, LFJ0=0.97),
      "th.d ff.d mf.d rf.d lf.d",
      "spread fingertips on the rim of an imagined 110 mm lid held off the palm, the thumb on the "
      "rim opposite"),
    # 13 Precision Sphere
    G(13, q(THJ5=0.67, THJ4=1.19, THJ3=0.02, THJ2=-0.6, THJ1=0.3,
           FFJ4=-0.25, FFJ3=0.8, FFJ0=0.89, MFJ3=0.72, MFJ0=0.92,
           RFJ4=-0.25, RFJ3=0.79, RFJ0=0.88, LFJ5=0.4, LFJ4=-0.34, LFJ3=0.63, LFJ0=0.88),
      "th.d ff.d mf.d rf.d lf.d",
      "cupped, spread fingertips on an imagined 64 mm ball held off the palm, the thumb below"),
    # 14 Tripod
    G(14, q(THJ5=1.04, THJ4=1.21, THJ3=-0.2, THJ2=-0.39, THJ1=-0.26,
           FFJ4=0.04, FFJ3=0.7, FFJ0=1.4, MFJ3=0.8, MFJ0=1.4, RFJ3=1.35, RFJ0=2.3,
           LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d mf.d",
      "thumb, index and middle fingertips converge on an imagined 25 mm object; ring and little "
      "folded"),
    # 15 Fixed Hook
    G(15, q(THJ5=0.2, THJ4=0.25, THJ2=0.1, THJ1=0.3, FFJ0=1.79, MFJ3=0.05, MFJ0=1.93,
           RFJ0=1.79, LFJ0=1.25),
      "ff.md mf.md rf.md lf.md",
      "fingers hooked round an imagined 20 mm handle, knuckles straight; the thumb idle"),
    # 16 Lateral
    G(16, q(THJ5=0.67, THJ4=0.6, THJ3=0.2, THJ2=0.29, THJ1=-0.23, FFJ3=0.9, FFJ0=1.6,
           MFJ3=1.3, MFJ0=2.3, RFJ3=1.3, RFJ0=2.3, LFJ3=1.3, LFJ0=2.3),
      "th.d ff.m",
      "the thumb pad presses an imagined key on the radial side of the curled index; the other "
      "fingers folded"),
    # 17 Index Finger Extension
    G(17, q(THJ5=0.62, THJ4=0.6, THJ3=0.2, THJ2=-0.07, THJ1=0.47, FFJ3=0.61, FFJ0=0.6,
           MFJ3=1.31, MFJ0=2.17, RFJ3=1.54, RFJ0=2.14, LFJ3=1.5, LFJ0=2.33),
      "palm th.d ff.md mf rf lf",
      "middle, ring and little wrap an imagined 26 mm handle running diagonally; the index "
      "stretched along it, the thumb on its side"),
    # 18 Extension Type
    G(18, q(THJ5=0.83, THJ4=1.11, THJ3=-0.01, THJ2=-0.03, THJ1=-0.26,
           FFJ4=-0.1, FFJ3=0.7, FFJ0=0.1, MFJ3=0.7, MFJ0=0.1, RFJ4=-0.1, RFJ3=0.7, RFJ0=0.1,
           LFJ3=0.9, LFJ0=0.5),
      "th.d ff.md mf.md rf.md",
      "straight index, middle and ring fingers on one face of an imagined 35 mm slab, the thumb pad"
      " on the other"),
    # 22 Parallel Extension
    G(22, q(THJ5=0.74, THJ4=1.11, THJ3=-0.02, THJ2=-0.06, THJ1=-0.26, FFJ3=1.2, FFJ0=0.05,
           MFJ3=1.2, MFJ0=0.05, RFJ3=1, RFJ0=0.05, LFJ3=1, LFJ0=0.05),
      "th.d ff.d mf.d rf.d lf.d",
      "straight fingers flexed at the knuckles over an imagined 6 mm plate, the thumb pad under it"),
    # 23 Adduction Grip
    G(23, q(THJ5=0.3, THJ4=0.2, THJ1=0.2, FFJ4=-0.05, FFJ3=0.01, FFJ0=0.27,
           MFJ4=0.05, MFJ3=0.01, MFJ0=0.59, RFJ3=0.5, RFJ0=0.8, LFJ3=0.5, LFJ0=0.8),
      "ff.m mf.m",
      "an imagined 9 mm rod held between the sides of the straight index and middle fingers"),
    # 24 Tip Pinch
    G(24, q(THJ5=0.81, THJ4=1.05, THJ3=-0.12, THJ2=-0.69, THJ1=0.5, FFJ3=0.93, FFJ0=1.6,
           MFJ3=0.7, MFJ0=1.6, RFJ3=0.7, RFJ0=1.6, LFJ3=0.7, LFJ0=1.6),
      "th.d ff.d",
      "the curled index tip meets the thumb tip on an imagined 3 mm object; the other fingers half "
      "flexed"),
    # 25 Lateral Tripod
    G(25, q(THJ5=0.97, THJ4=0.7, THJ3=0.2, THJ2=-0.19, THJ1=-0.26,
           FFJ4=-0.1, FFJ3=0.6, FFJ0=0.7, MFJ3=0.9, MFJ0=1.3, RFJ3=1.35, RFJ0=2.3,
           LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d mf.d",
      "an imagined 8 mm rod between the thumb and index pads, resting on the middle finger's side"),
    # 26 Sphere 4 Finger
    G(26, q(THJ5=0.75, THJ4=1.22, THJ3=0.03, THJ2=-0.69, THJ1=0.91,
           FFJ4=-0.14, FFJ3=0.89, FFJ0=1.52, MFJ4=-0.04, MFJ3=0.74, MFJ0=1.4,
           RFJ4=-0.23, RFJ3=0.78, RFJ0=1.4, LFJ3=1.35, LFJ0=2.3),
      "th.md ff.md mf.md rf.md",
      "index, middle, ring and thumb wrap an imagined 60 mm ball off the palm; the little finger "
      "folded"),
    # 27 Quadpod
    G(27, q(THJ5=1.04, THJ4=1.22, THJ3=0.02, THJ2=-0.69, THJ1=0.55,
           FFJ4=0.04, FFJ3=0.7, FFJ0=1.3, MFJ3=0.75, MFJ0=1.35,
           RFJ4=0.04, RFJ3=0.85, RFJ0=1.35, LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d mf.d rf.d",
      "thumb, index, middle and ring fingertips converge on an imagined 30 mm object; the little "
      "finger folded"),
    # 28 Sphere 3 Finger
    G(28, q(THJ5=0.74, THJ4=1.02, THJ3=0.01, THJ2=-0.69, THJ1=0.95,
           FFJ4=0.08, FFJ3=0.61, FFJ0=1.57, MFJ4=-0.02, MFJ3=0.7, MFJ0=1.6,
           RFJ3=1.35, RFJ0=2.3, LFJ3=1.35, LFJ0=2.3),
      "th.md ff.md mf.md",
      "index, middle and thumb wrap an imagined 50 mm ball; ring and little folded"),
    # 29 Stick
    G(29, q(THJ5=0.68, THJ4=0.49, THJ3=-0.07, THJ2=0.61, THJ1=-0.16, FFJ3=0.5, FFJ0=0.6,
           MFJ3=1, MFJ0=1.8, RFJ3=1, RFJ0=1.8, LFJ3=1, LFJ0=1.8),
      "th.d ff.p",
      "the thumb pad presses an imagined 8 mm stick against the radial side of the half-extended "
      "index"),
    # 30 Palmar
    G(30, q(THJ5=-0.12, THJ4=0.6, THJ3=0.02, THJ2=0.69, THJ1=1.53, FFJ3=1.4, FFJ0=1.81,
           MFJ3=1.3, MFJ0=1.56, RFJ3=1.3, RFJ0=1.24, LFJ3=1.3, LFJ0=1),
      "palm th.d ff.md mf.md rf.md lf.md",
      "an imagined 46 mm block pressed into the palm by fingers hooked over its edge; the thumb on "
      "its side"),
    # 31 Ring
    G(31, q(THJ5=0.68, THJ4=0.6, THJ3=0.2, THJ2=-0.69, THJ1=0.93, FFJ3=0.67, FFJ0=1.97,
           MFJ3=0.5, MFJ0=0.9, RFJ3=0.5, RFJ0=0.9, LFJ3=0.5, LFJ0=0.9),
      "th.md ff.md",
      "index and thumb close a ring round an imagined 36 mm cylinder; the other fingers relaxed"),
    # 32 Ventral
    G(32, q(THJ5=1.04, THJ4=0.7, THJ3=0.15, THJ2=0.25, THJ1=-0.23, FFJ3=0.3, FFJ0=0.3,
           MFJ3=1.3, MFJ0=2.3, RFJ3=1.3, RFJ0=2.3, LFJ3=1.3, LFJ0=2.3),
      "th.d ff.pm",
      "the thumb pad presses an imagined 8 mm rod against the palmar side of the straight index; "
      "the other fingers folded"),
    # 33 Inferior Pincer
    G(33, q(THJ5=0.8, THJ4=0.97, THJ3=-0.02, THJ2=-0.18, THJ1=-0.26, FFJ3=1, FFJ0=0.25,
           MFJ3=1.35, MFJ0=2.3, RFJ3=1.35, RFJ0=2.3, LFJ3=1.35, LFJ0=2.3),
      "th.d ff.d",
      "the thumb pad meets the pad of the almost straight index on an imagined 8 mm object; the "
      "other fingers folded"),
)
# fmt: on
