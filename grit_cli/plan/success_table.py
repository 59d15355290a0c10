"""The object-category x taxonomy success table the offline planner uses as its prior.

`grit eval --taxonomy all` writes it as JSON: {"schema": 1, "success": {taxonomy_slug:
{category: success_rate_0_to_1}}}; a CSV with columns taxonomy,category,success is read too
(taxonomy as slug, name or Feix id; success as a rate in 0..1 or a percentage).
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

from grit_cli.artifacts import read_json
from grit_cli.errors import GritError
from grit_cli.taxonomy.feix import CATEGORIES, PAPER_NAMES, PAPER_TABLE_I, lookup

SCHEMA = 1

# The GRIT paper's Table I ("Success rates (%) across grasp taxonomies and object categories"):
# its trained policy on the RoboCasa subset of Objaverse, 240 trials per object (8 approach
# directions x 30), /work/shared/paper/grit-paper.tex, table `tab: obj-SR`. Columns: Fruit &
# Vegetable, Household, Packed Goods; rows in the order of feix.PAPER_TABLE_I; percentages.
_PAPER_PERCENT = (
    (88.38, 76.71, 94.19),  # Large Diameter
    (88.55, 76.80, 94.31),  # Medium Diameter (Feix: Medium Wrap)
    (86.67, 78.65, 93.76),  # Small Diameter
    (86.14, 75.18, 93.13),  # Adducted Thumb
    (84.50, 75.68, 92.06),  # Prismatic 4 Finger
    (82.75, 72.60, 90.56),  # Prismatic 3 Finger
    (82.09, 72.00, 89.82),  # Prismatic 2 Finger
    (84.81, 74.28, 91.96),  # Palmar Pinch
    (63.71, 66.53, 79.46),  # Tip Pinch
    (88.78, 76.16, 93.74),  # Power Sphere
    (81.53, 71.07, 89.01),  # Tripod
    (70.40, 67.78, 83.54),  # Lateral
    (83.97, 73.22, 90.71),  # Extension Type
    (85.97, 73.38, 92.74),  # Sphere 4 Finger
    (77.55, 70.66, 87.33),  # Sphere 3 Finger
    (87.22, 75.25, 93.42),  # Ventral
)
assert len(_PAPER_PERCENT) == len(PAPER_TABLE_I)
assert not set(PAPER_NAMES) - set(PAPER_TABLE_I)


@dataclasses.dataclass(frozen=True)
class SuccessTable:
    """Success rate (0..1) per taxonomy slug and object category, and where it came from."""

    success: dict[str, dict[str, float]]
    source: str

    def rate(self, slug: str, category: str | None) -> float | None:
        """The measured rate, the mean over categories when `category` is None, or None if unmeasured."""
        row = self.success.get(slug)
        if not row:
            return None
        if category is None:
            return sum(row.values()) / len(row)
        return row.get(category)

    def to_json(self) -> dict:
        return {"schema": SCHEMA, "success": self.success}


def paper_table() -> SuccessTable:
    """The paper's Table I in the table format (16 types x 3 categories, rates 0..1)."""
    success = {
        lookup(name).slug: {cat: round(p / 100, 4) for cat, p in zip(CATEGORIES, row, strict=True)}
        for name, row in zip(PAPER_TABLE_I, _PAPER_PERCENT, strict=True)
    }
    return SuccessTable(success, "GRIT paper, Table I (Objaverse/RoboCasa, 240 trials per object)")


def load_success_table(path: Path) -> SuccessTable:
    """Read a success table from JSON (grit eval's format) or CSV, validating every entry."""
    path = Path(path)
    if not path.exists():
        raise GritError(
            f"success table {path} does not exist: run grit eval --taxonomy all, or check the path"
        )
    rows: list[tuple[str, str, object]] = []
    if path.suffix.lower() == ".csv":
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            need = {"taxonomy", "category", "success"}
            if not reader.fieldnames or not need <= {c.strip() for c in reader.fieldnames}:
                raise GritError(
                    f"{path} must have the columns taxonomy,category,success (got {reader.fieldnames})"
                )
            for r in reader:
                r = {k.strip(): (v or "").strip() for k, v in r.items() if k}
                rows.append((r["taxonomy"], r["category"], r["success"]))
    else:
        data = read_json(path, "fix it or pass a CSV")
        if not isinstance(data, dict) or not isinstance(data.get("success"), dict):
            expected = '{"schema": 1, "success": {taxonomy_slug: {category: rate}}}'
            raise GritError(f"{path} has no 'success' object: expected {expected}")
        if data.get("schema", SCHEMA) != SCHEMA:
            raise GritError(
                f"{path} has schema {data.get('schema')}; this grit reads schema {SCHEMA}: rerun grit eval"
            )
        for tax, row in data["success"].items():
            if not isinstance(row, dict):
                raise GritError(f"{path}: success['{tax}'] must map categories to rates")
            rows += [(tax, cat, v) for cat, v in row.items()]
    if not rows:
        raise GritError(f"{path} holds no success rates: rerun grit eval --taxonomy all")
    values = []
    for tax, cat, v in rows:
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise GritError(f"{path}: success of {tax} on {cat} is {v!r}, not a number") from None
        values.append(x)
    scale = 0.01 if max(values) > 1.0 else 1.0  # percentages
    success: dict[str, dict[str, float]] = {}
    for (tax, cat, _), x in zip(rows, values, strict=True):
        try:
            slug = lookup(tax).slug
        except GritError as e:
            raise GritError(f"{path}: {e.message}") from None
        if cat not in CATEGORIES:
            raise GritError(f"{path}: unknown object category '{cat}' (categories: {', '.join(CATEGORIES)})")
        if not 0.0 <= x * scale <= 1.0:
            raise GritError(f"{path}: success of {tax} on {cat} is {x}, outside 0..1 (or 0..100 %)")
        success.setdefault(slug, {})[cat] = x * scale
    return SuccessTable(success, str(path))
