"""Per-trial results: one row per (object, taxonomy, direction, trial), in memory and in trials.h5.

The HDF5 layout is described beside EVAL in grit_cli/artifacts.py. Strings (object, category and
taxonomy names) are stored once as JSON lists in the root attributes and the rows hold indices
into them, so a 2.7-million-trial `all` run stays a few tens of megabytes.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grit_cli.artifacts import EVAL, h5_stamp, open_h5
from grit_cli.errors import GritError
from grit_cli.task.episode import MEASUREMENTS

# column -> dtype: the schedule, what the environment measured (MEASUREMENTS' trial columns: success,
# precision, mje, lift_height, length, failed), the command read back
COLUMNS: dict[str, Any] = {
    "index": np.int64,  # position in the full (unsharded) trial list
    "object": np.int32,  # into names["objects"]
    "category": np.int16,  # into names["categories"]
    "taxonomy": np.int16,  # into names["taxonomies"]
    "direction": np.int16,  # approach azimuth = direction * 360 / directions
    "trial": np.int32,  # randomized initial wrist position number within a direction
    "seed": np.int64,  # seed of the environment generator that drew the initial wrist position
    "world": np.int32,  # the environment world that ran it
    **{m.name: m.dtype for m in MEASUREMENTS if m.trial},
    "azimuth": np.float32,  # commanded approach azimuth, read back from the environment (rad)
    "elevation": np.float32,  # commanded approach elevation (rad)
}
NAME_LISTS = ("objects", "categories", "taxonomies", "taxonomy_names", "feix_ids", "finger_groups")


@dataclasses.dataclass
class Trials:
    """Columns of equal length (see COLUMNS) and the name lists their indices point into."""

    columns: dict[str, np.ndarray]
    names: dict[str, list]  # objects, categories, taxonomies (slugs), taxonomy_names, feix_ids, finger_groups
    attrs: dict[str, Any] = dataclasses.field(default_factory=dict)  # provenance: run, objects, protocol

    def __post_init__(self) -> None:
        n = {len(v) for v in self.columns.values()}
        if len(n) > 1:
            raise ValueError(f"trial columns differ in length: {n}")
        for k, dt in COLUMNS.items():
            if k in self.columns:
                self.columns[k] = np.asarray(self.columns[k], dtype=dt)

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def select(self, mask: np.ndarray) -> Trials:
        """The rows where `mask` holds (same name lists)."""
        return Trials({k: v[mask] for k, v in self.columns.items()}, self.names, dict(self.attrs))

    def codes(self, key: str) -> tuple[np.ndarray, list[str]]:
        """Integer codes per row and the names they index, for object, category, taxonomy or finger_group."""
        if key == "finger_group":
            groups = sorted(set(self.names["finger_groups"]))
            of_tax = np.array([groups.index(g) for g in self.names["finger_groups"]], np.int64)
            return of_tax[self["taxonomy"]], groups
        lists = {"object": "objects", "category": "categories", "taxonomy": "taxonomies"}
        return self[key].astype(np.int64), list(self.names[lists[key]])

    def label(self, key: str) -> np.ndarray:
        """Per-row names of an index column: object, category, taxonomy or finger_group."""
        if key == "finger_group":
            return np.asarray(self.names["finger_groups"], dtype=object)[self["taxonomy"]]
        lists = {"object": "objects", "category": "categories", "taxonomy": "taxonomies"}
        return np.asarray(self.names[lists[key]], dtype=object)[self[key]]

    def sorted(self) -> Trials:
        """Rows in the order of the unsharded trial list."""
        order = np.argsort(self["index"], kind="stable")
        return Trials({k: v[order] for k, v in self.columns.items()}, self.names, dict(self.attrs))


def empty_columns(n: int) -> dict[str, np.ndarray]:
    """Columns for n trials, measurements NaN / zero until filled."""
    out = {}
    for k, dt in COLUMNS.items():
        out[k] = np.full(n, np.nan, dt) if np.issubdtype(dt, np.floating) else np.zeros(n, dt)
    return out


def write_trials(path: str | Path, t: Trials) -> None:
    """Write trials.h5 (the caller makes the write atomic)."""
    import h5py

    with h5py.File(path, "w") as f:
        h5_stamp(f, EVAL)
        for k in NAME_LISTS:
            f.attrs[k] = json.dumps(list(t.names[k]))
        for k, v in t.attrs.items():
            f.attrs[k] = v if isinstance(v, str | int | float) else json.dumps(v, default=str)
        f.attrs["n_trials"] = len(t)
        g = f.create_group("trials")
        opts = dict(compression="gzip", compression_opts=4, shuffle=True) if len(t) > 4096 else {}
        for k in COLUMNS:
            g.create_dataset(k, data=t.columns[k], **opts)


def read_trials(path: str | Path) -> Trials:
    """Read a trials.h5 written by grit eval; GritError naming the file if it is not one."""
    path = Path(path)
    with open_h5(path, EVAL) as f:
        try:
            names = {k: json.loads(f.attrs[k]) for k in NAME_LISTS}
            cols = {k: f["trials"][k][()] for k in COLUMNS}
        except (KeyError, json.JSONDecodeError) as e:
            raise GritError(f"{path} is incomplete ({e}): rerun grit eval --force") from None
        attrs = {}
        for k, v in f.attrs.items():
            if k in NAME_LISTS or k.startswith("grit_") or k == "n_trials":
                continue
            v = v.item() if isinstance(v, np.generic) else v
            if isinstance(v, str) and v[:1] in "[{":
                try:
                    v = json.loads(v)
                except json.JSONDecodeError:
                    pass
            attrs[k] = v
    return Trials(cols, names, attrs)


def merge(parts: Sequence[Trials], where: Sequence[str]) -> Trials:
    """Concatenate shards of one protocol: same name lists and protocol, no trial twice."""
    if not parts:
        raise GritError("nothing to merge: pass the shard folders of one grit eval --shard run")
    first, w0 = parts[0], where[0]
    for p, w in zip(parts[1:], where[1:], strict=True):
        for k in NAME_LISTS:
            if p.names[k] != first.names[k]:
                raise GritError(f"{w} and {w0} differ in their {k}: they are not shards of one evaluation")
        for k in ("protocol", "run", "object_set", "mode", "task"):
            if p.attrs.get(k) != first.attrs.get(k):
                raise GritError(f"{w} and {w0} differ in '{k}': they are not shards of one evaluation")
        ck = [(x.attrs.get("policy") or {}).get("checkpoint") for x in (p, first)]
        if ck[0] != ck[1]:
            raise GritError(
                f"{w} and {w0} evaluated different checkpoints ({ck[0]}, {ck[1]}): rerun the shards"
            )
    cols = {k: np.concatenate([p.columns[k] for p in parts]) for k in COLUMNS}
    idx, counts = np.unique(cols["index"], return_counts=True)
    if (counts > 1).any():
        raise GritError(
            f"trial {int(idx[counts > 1][0])} appears in more than one shard: pass each shard once"
        )
    attrs = {k: v for k, v in first.attrs.items() if k != "shard"}
    return Trials(cols, first.names, attrs).sorted()
