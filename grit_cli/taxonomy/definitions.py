"""Where template definitions come from: the hand's folder and users' custom grasp files.

Built-in definitions of a hand live in the grasps.toml beside its description (grit_cli/hands/<name>/,
hands.registry): one [[grasp]] per Feix type, with feix_id, q_ref, engaged and description. A user's
custom grasp file (TOML or JSON) holds one definition, or a list under `template`:

    name = "Mug Handle Hook"      # its own name (not a Feix type's)
    based_on = 15                 # optional Feix id: class, opposition, thumb and vf2 default to its
    class = "power"               # required without based_on; likewise opposition, thumb, vf2
    opposition = "palm"
    thumb = "adducted"
    vf2 = [2, 3, 4, 5]
    engaged = ["ffmiddle", "ffdistal", "mfmiddle", "mfdistal"]   # link keys with b = 1
    description = "fingers hooked through a mug handle"
    [q_ref]                       # by actuator key (unnamed ones are 0), or a list of D numbers
    FFJ3 = 0.2
    FFJ0 = 2.4
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from pathlib import Path
from typing import Any

from grit_cli.artifacts import sha256_json
from grit_cli.errors import GritError
from grit_cli.hands import HandDescription
from grit_cli.hands.registry import grasps_file
from grit_cli.taxonomy.templates import GraspDefinition

KEYS = {
    "name",
    "based_on",
    "feix_id",
    "class",
    "opposition",
    "thumb",
    "vf2",
    "engaged",
    "b",
    "q_ref",
    "description",
}


def builtin_definitions(hand: HandDescription) -> tuple[GraspDefinition, ...]:
    """The definitions in the hand's grasps.toml (none for a hand without one)."""
    path = grasps_file(hand.path)
    if path is None:
        return ()
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise GritError(f"grasp definitions {path} are not valid TOML ({e}): fix the file") from e
    items = data.get("grasp", [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise GritError(f"grasp definitions {path} must be a list of [[grasp]] tables: fix the file")
    return tuple(
        _definition(x, hand, f"{path} ([[grasp]] #{i + 1})", custom=False) for i, x in enumerate(items)
    )


def definitions_hash(defs: tuple[GraspDefinition, ...]) -> str:
    """Content hash of definitions, so a changed q_ref makes the written templates stale."""
    return sha256_json([dataclasses.asdict(d) for d in defs])


def read_custom(path: Path, hand: HandDescription) -> list[GraspDefinition]:
    """Definitions in a user's custom grasp file (TOML or JSON)."""
    path = Path(path)
    if not path.exists():
        raise GritError(f"custom grasp file {path} does not exist: check the path")
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        kind = "JSON" if path.suffix == ".json" else "TOML"
        raise GritError(f"custom grasp file {path} is not valid {kind} ({e}): fix the file") from e
    items = data.get("template", [data]) if isinstance(data, dict) else data
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise GritError(f"custom grasp file {path} must hold one grasp or a list 'template' of them: fix it")
    return [
        _definition(x, hand, f"custom grasp file {path}" + (f" (#{i + 1})" if len(items) > 1 else ""))
        for i, x in enumerate(items)
    ]


def _definition(x: dict[str, Any], hand: HandDescription, where: str, custom: bool = True) -> GraspDefinition:
    """A definition; a custom grasp needs its own name, a built-in one is the Feix type of its feix_id."""
    unknown = sorted(set(x) - KEYS)
    if unknown:
        raise GritError(f"{where}: unknown key '{unknown[0]}' (keys: {', '.join(sorted(KEYS))}); fix it")
    if custom and (not isinstance(x.get("name"), str) or not x["name"].strip()):
        raise GritError(f"{where}: needs a 'name' for the custom grasp; add one")
    base = x.get("based_on", x.get("feix_id"))
    if (base is not None or not custom) and (not isinstance(base, int) or isinstance(base, bool)):
        raise GritError(f"{where}: 'based_on' must be a Feix id (an integer 1-33); fix it")
    q = x.get("q_ref")
    if isinstance(q, list):
        if len(q) != hand.D or not all(_is_number(v) for v in q):
            raise GritError(f"{where}: 'q_ref' as a list must hold {hand.D} numbers ({hand.name}); fix it")
        q = dict(zip(hand.actuator_keys, q, strict=True))
    if not isinstance(q, dict) or not all(_is_number(v) for v in q.values()):
        raise GritError(f"{where}: needs 'q_ref', a table of actuator key = angle (or a list); add it")
    engaged = x.get("engaged")
    if engaged is None and isinstance(x.get("b"), list):
        b = x["b"]
        if len(b) != hand.L:
            raise GritError(f"{where}: 'b' must hold {hand.L} values ({hand.name}'s links); fix it")
        engaged = [k for k, v in zip(hand.link_keys, b, strict=True) if v]
    if not isinstance(engaged, list) or not all(isinstance(k, str) for k in engaged):
        raise GritError(f"{where}: needs 'engaged', the list of link keys that touch the object; add it")
    vf2 = x.get("vf2")
    if vf2 is not None and (not isinstance(vf2, list) or not all(isinstance(v, int) for v in vf2)):
        raise GritError(f"{where}: 'vf2' must be a list of digits 1-5; fix it")
    if not custom:  # the values as written: definitions_hash, and so the templates' manifest, sees them
        return GraspDefinition(feix_id=base, q={str(k): v for k, v in q.items()}, engaged=tuple(engaged),
                               description=str(x.get("description", "")))  # fmt: skip
    return GraspDefinition(
        feix_id=base,
        q={str(k): float(v) for k, v in q.items()},
        engaged=tuple(engaged),
        description=str(x.get("description", "")),
        name=x["name"].strip(),
        grasp_class=x.get("class"),
        opposition=x.get("opposition"),
        thumb=x.get("thumb"),
        vf2=tuple(vf2) if vf2 is not None else None,
        custom=True,
    )


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)
