"""A hand as data: its MJCF source, the D finger actuators, the L contact links and their fingerpads.

    hand = load_hand("shadow_hand")      # grit_cli/hands/shadow_hand/hand.toml
    hand = load_hand("my_hand.toml")     # a user's hand: their MJCF plus a description file

The description file (TOML) has the keys of grit_cli/hands/shadow_hand/hand.toml: `name`, `[model]`
(`menagerie` + `entry`, or `mjcf` relative to the file; `root_body`; `remove_joints`), `[wrist]`
(`body`, `pos`, `quat`, `palm_normal`, `finger_axis`, `solref`, `solimp`), `[[actuator]]` (`key`,
`name`) and `[[link]]` (`key`, `body`, `digit`, optional `bodies`, `pad_origin`, `pad_normal`).

Hand frame: the site "wrist" of the built model (the `[wrist]` body frame offset by pos/quat), by
convention +z out of the palm (the palm normal, the approach direction), +x from the wrist towards
the fingertips, +y = z x x; `palm_normal` and `finger_axis` state it in the description. It is also
the frame of the floating root body "hand_root" and of the mocap body "wrist_target", so the free
joint's qpos and the mocap pose are both the wrist pose. Template contact points p and normals n
are expressed in it.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from grit_cli.errors import GritError
from grit_cli.hands.registry import DEFAULT_HAND, available_hands, description_file


@dataclasses.dataclass(frozen=True)
class Link:
    """One link that may touch an object, with its fingerpad."""

    key: str  # short name used by template definitions, e.g. "ffdistal"
    body: str
    digit: int  # 0 palm, 1 thumb, 2 index, 3 middle, 4 ring, 5 little
    bodies: tuple[str, ...]  # bodies whose contacts count as this link, `body` first
    pad_origin: tuple[float, float, float]  # link frame: a point inside the link under the pad
    pad_normal: tuple[float, float, float]  # link frame: the outward direction of the pad

    @property
    def pad_site(self) -> str:
        return f"{self.key}_pad"


@dataclasses.dataclass(frozen=True)
class HandDescription:
    """Everything grit needs to know about a hand; built models come from `build_spec()`."""

    name: str
    display_name: str
    path: Path  # the description file
    menagerie: str | None
    entry: str | None
    mjcf: Path | None
    root_body: str
    remove_joints: tuple[str, ...]
    wrist_body: str
    wrist_pos: tuple[float, float, float]
    wrist_quat: tuple[float, float, float, float]
    palm_normal: tuple[float, float, float]  # hand frame
    finger_axis: tuple[float, float, float]  # hand frame
    weld_solref: tuple[float, ...]
    weld_solimp: tuple[float, ...]
    actuator_keys: tuple[str, ...]
    actuators: tuple[str, ...]  # the D finger actuators: the order of q, q_ref and delta-q
    link_specs: tuple[Link, ...]

    # ------------------------------------------------------------------ names
    @property
    def links(self) -> tuple[str, ...]:
        """The L link body names (palm + phalanges)."""
        return tuple(lk.body for lk in self.link_specs)

    @property
    def link_keys(self) -> tuple[str, ...]:
        return tuple(lk.key for lk in self.link_specs)

    @property
    def link_digit(self) -> tuple[int, ...]:
        return tuple(lk.digit for lk in self.link_specs)

    @property
    def link_bodies(self) -> tuple[tuple[str, ...], ...]:
        """Per link, every body whose contacts count as that link."""
        return tuple(lk.bodies for lk in self.link_specs)

    @property
    def pad_sites(self) -> tuple[str, ...]:
        return tuple(lk.pad_site for lk in self.link_specs)

    @property
    def D(self) -> int:
        return len(self.actuators)

    @property
    def L(self) -> int:
        return len(self.link_specs)

    def link_index(self, key: str) -> int:
        """Index of a link by key or body name."""
        for i, lk in enumerate(self.link_specs):
            if key in (lk.key, lk.body):
                return i
        raise GritError(f"hand {self.name} has no link '{key}' (links: {', '.join(self.link_keys)})")

    def actuator_index(self, key: str) -> int:
        """Index in q of an actuator by key or actuator name."""
        for i, (k, a) in enumerate(zip(self.actuator_keys, self.actuators, strict=True)):
            if key in (k, a):
                return i
        raise GritError(
            f"hand {self.name} has no actuator '{key}' (actuators: {', '.join(self.actuator_keys)})"
        )

    # ------------------------------------------------------------------ model
    def build_spec(self):
        """The floating hand as a fresh mujoco.MjSpec (no floor, table or object)."""
        from grit_cli.hands.model import build_spec

        return build_spec(self)

    def model(self):
        """A compiled model of the floating hand, shared and cached: do not modify it."""
        from grit_cli.hands.model import compiled_model

        return compiled_model(self)

    def source_files(self) -> list[Path]:
        """The MJCF file(s) and assets the hand is built from (for artifact hashes)."""
        from grit_cli.hands.model import source_files

        return source_files(self)

    def actuator_ids(self, model) -> np.ndarray:
        from grit_cli.hands.kinematics import actuator_ids

        return actuator_ids(self, model)

    def q_limits(self, model) -> np.ndarray:
        """(D, 2) actuator control ranges, in q units."""
        from grit_cli.hands.kinematics import q_limits

        return q_limits(self, model)

    def get_q(self, model, data) -> np.ndarray:
        """(D,) q read as actuator lengths (J1 + J2 for the coupled J0 actuators)."""
        return np.asarray(data.actuator_length[self.actuator_ids(model)], dtype=float).copy()

    def set_q(self, model, data, q) -> None:
        """Put the hand at actuator-space q (coupled J0 split evenly into J1 and J2) and run FK."""
        from grit_cli.hands.kinematics import set_q

        set_q(self, model, data, q)

    def set_wrist_pose(self, model, data, pos, quat) -> None:
        """Place the floating hand and its wrist target at a wrist pose (world frame)."""
        from grit_cli.hands.kinematics import set_wrist_pose

        set_wrist_pose(model, data, pos, quat)

    def pad_frames(self, model, data) -> tuple[np.ndarray, np.ndarray]:
        """(L, 3) fingerpad centres and (L, 3) outward pad normals in the hand frame."""
        from grit_cli.hands.kinematics import pad_frames

        return pad_frames(self, model, data)

    def q_from_keys(self, values: dict[str, float], where: str = "") -> np.ndarray:
        """A (D,) q from {actuator key: value}; unnamed actuators are 0."""
        q = np.zeros(self.D)
        for k, v in values.items():
            try:
                q[self.actuator_index(k)] = float(v)
            except GritError as e:
                raise GritError(f"{where}: {e.message}" if where else e.message) from None
        return q


# ----------------------------------------------------------------------------- loading


def load_hand(name_or_path: str | Path = DEFAULT_HAND) -> HandDescription:
    """A hand by package name (grit_cli/hands/<name>/, hands.registry) or by the path of a user's
    description file."""
    text = str(name_or_path)
    if not text.strip():
        raise GritError(f"the hand is empty: use one of {', '.join(available_hands())} or a description file")
    p = Path(text)
    if p.suffix == ".toml" or p.exists():
        return _load(p.resolve())
    builtin = description_file(text)
    if builtin is None:
        raise GritError(
            f"unknown hand '{text}': use one of {', '.join(available_hands())} "
            "or the path of a hand description file (.toml)"
        )
    return _load(builtin)


def _load(path: Path) -> HandDescription:
    if not path.exists():
        raise GritError(f"hand description {path} does not exist: check the path")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise GritError(f"hand description {path} is not valid TOML ({e}): fix the file") from e
    r = _Reader(path, data)
    model = r.table("model")
    model.setdefault("remove_joints", [])
    wrist = r.table("wrist")
    menagerie = model.get("menagerie")
    mjcf = model.get("mjcf")
    if (menagerie is None) == (mjcf is None):
        raise r.error("[model] needs exactly one of 'menagerie' (with 'entry') or 'mjcf'")
    acts = r.list_of_tables("actuator")
    links = r.list_of_tables("link")
    if not acts or not links:
        raise r.error("needs at least one [[actuator]] and one [[link]]")
    link_specs = []
    for i, lk in enumerate(links):
        where = f"[[link]] #{i + 1}"
        body = r.str(lk, "body", where)
        bodies = tuple(r.str_list(lk, "bodies", where)) if "bodies" in lk else (body,)
        if bodies[0] != body:
            bodies = (body, *[b for b in bodies if b != body])
        digit = r.int(lk, "digit", where)
        if not 0 <= digit <= 5:
            raise r.error(f"{where}: digit must be 0 (palm) to 5 (little finger), not {digit}")
        link_specs.append(
            Link(
                key=r.str(lk, "key", where),
                body=body,
                digit=digit,
                bodies=bodies,
                pad_origin=r.vec(lk, "pad_origin", 3, where),
                pad_normal=_unit(r.vec(lk, "pad_normal", 3, where), r, where),
            )
        )
    keys = [lk.key for lk in link_specs]
    act_keys = [r.str(a, "key", "[[actuator]]") for a in acts]
    for what, names in (("link key", keys), ("actuator key", act_keys)):
        dup = sorted({k for k in names if names.count(k) > 1})
        if dup:
            raise r.error(f"duplicate {what} {', '.join(dup)}")
    return HandDescription(
        name=r.str(data, "name", "top level"),
        display_name=str(data.get("display_name", data.get("name", ""))),
        path=path,
        menagerie=str(menagerie) if menagerie is not None else None,
        entry=str(model["entry"]) if "entry" in model else None,
        mjcf=(path.parent / str(mjcf)).resolve() if mjcf is not None else None,
        root_body=r.str(model, "root_body", "[model]"),
        remove_joints=tuple(r.str_list(model, "remove_joints", "[model]")),
        wrist_body=r.str(wrist, "body", "[wrist]"),
        wrist_pos=r.vec(wrist, "pos", 3, "[wrist]", default=(0.0, 0.0, 0.0)),
        wrist_quat=r.vec(wrist, "quat", 4, "[wrist]", default=(1.0, 0.0, 0.0, 0.0)),
        palm_normal=_unit(r.vec(wrist, "palm_normal", 3, "[wrist]"), r, "[wrist] palm_normal"),
        finger_axis=_unit(r.vec(wrist, "finger_axis", 3, "[wrist]"), r, "[wrist] finger_axis"),
        weld_solref=r.vec(wrist, "solref", 2, "[wrist]", default=(0.01, 1.0)),
        weld_solimp=r.vec(wrist, "solimp", 5, "[wrist]", default=(0.99, 0.99, 0.001, 0.5, 2.0)),
        actuator_keys=tuple(act_keys),
        actuators=tuple(r.str(a, "name", "[[actuator]]") for a in acts),
        link_specs=tuple(link_specs),
    )


def _unit(v: tuple[float, ...], r: _Reader, where: str) -> tuple[float, float, float]:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise r.error(f"{where}: a direction must not be zero")
    return tuple(float(x) / n for x in v)  # type: ignore[return-value]


class _Reader:
    """Typed access to the parsed TOML, with one-sentence errors that name the file."""

    def __init__(self, path: Path, data: dict[str, Any]):
        self.path = path
        self.data = data

    def error(self, what: str) -> GritError:
        return GritError(f"hand description {self.path}: {what}; fix the file")

    def table(self, key: str) -> dict[str, Any]:
        t = self.data.get(key)
        if not isinstance(t, dict):
            raise self.error(f"missing the [{key}] table")
        return t

    def list_of_tables(self, key: str) -> list[dict[str, Any]]:
        t = self.data.get(key, [])
        if not isinstance(t, list) or not all(isinstance(x, dict) for x in t):
            raise self.error(f"'{key}' must be a list of [[{key}]] tables")
        return t

    def str(self, t: dict, key: str, where: str) -> str:
        v = t.get(key)
        if not isinstance(v, str) or not v:
            raise self.error(f"{where} needs a string '{key}'")
        return v

    def int(self, t: dict, key: str, where: str) -> int:
        v = t.get(key)
        if not isinstance(v, int) or isinstance(v, bool):
            raise self.error(f"{where} needs an integer '{key}'")
        return v

    def str_list(self, t: dict, key: str, where: str) -> list[str]:
        v = t.get(key)
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.error(f"{where}: '{key}' must be a list of strings")
        return v

    def vec(self, t: dict, key: str, n: int, where: str, default=None) -> tuple[float, ...]:
        v = t.get(key, default)
        ok = isinstance(v, list | tuple) and len(v) == n
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        if not ok:
            raise self.error(f"{where}: '{key}' must be a list of {n} numbers")
        return tuple(float(x) for x in v)
