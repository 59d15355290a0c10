"""plan.json / plans.json: what `grit plan` writes and what `grit eval --plan` and a robot stack
read. The contract (keys, frames, schema version) is documented in grit_cli/artifacts.py."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from grit_cli.artifacts import PLAN_FILE, PLAN_JSON_SCHEMA, PLAN_REQUIRED_KEYS, PLANS_FILE, read_json
from grit_cli.errors import GritError
from grit_cli.plan.candidates import matrix_from_quat
from grit_cli.taxonomy.feix import BY_ID


def make_plan(
    *,
    taxonomy,
    candidate,
    backend: str,
    model: str,
    rationale: str,
    raw: str,
    task: str,
    image: str | None,
    **extra: Any,
) -> dict[str, Any]:
    """One plan as a JSON-ready dict: the contract's keys first, then `extra` (context, provenance)."""
    plan = {
        "schema": PLAN_JSON_SCHEMA,
        "taxonomy": {"id": taxonomy.id, "name": taxonomy.name, "slug": taxonomy.slug},
        "wrist_quat_wxyz": [round(float(x), 9) for x in candidate.quat_wxyz],
        "approach": [round(float(x), 9) for x in candidate.approach],
        "candidate": candidate.index,
        "backend": backend,
        "model": model,
        "rationale": rationale,
        "raw": raw,
        "task": task,
        "image": image,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    plan.update(extra)
    return plan


def validate_plan(plan: Any, where: str) -> dict[str, Any]:
    """Check one plan against the contract; returns it, or fails naming `where` and the fix."""
    fix = "rerun grit plan"
    if not isinstance(plan, Mapping):
        raise GritError(f"{where} is not a plan object: {fix}")
    missing = [k for k in PLAN_REQUIRED_KEYS if k not in plan]
    if missing:
        raise GritError(f"{where} lacks {', '.join(missing)}: {fix}")
    if plan["schema"] != PLAN_JSON_SCHEMA:
        raise GritError(f"{where} has schema {plan['schema']}; this grit reads {PLAN_JSON_SCHEMA}: {fix}")
    tax = plan["taxonomy"]
    if not isinstance(tax, Mapping) or BY_ID.get(tax.get("id")) is None:
        raise GritError(f"{where} names no known Feix taxonomy id: {fix}")
    if BY_ID[tax["id"]].slug != tax.get("slug"):
        raise GritError(f"{where}: taxonomy id {tax['id']} and slug {tax.get('slug')!r} disagree: {fix}")
    try:
        q = np.asarray(plan["wrist_quat_wxyz"], dtype=float)
        a = np.asarray(plan["approach"], dtype=float)
    except (TypeError, ValueError):
        raise GritError(f"{where}: wrist_quat_wxyz and approach must be lists of numbers: {fix}") from None
    # written as `not (... <= ...)` so that NaN fails the checks instead of passing them
    if q.shape != (4,) or not abs(np.linalg.norm(q) - 1) <= 1e-4:
        raise GritError(f"{where}: wrist_quat_wxyz must be a unit quaternion (w, x, y, z): {fix}")
    if a.shape != (3,) or not abs(np.linalg.norm(a) - 1) <= 1e-4:
        raise GritError(f"{where}: approach must be a unit 3-vector: {fix}")
    if not np.dot(matrix_from_quat(q)[:, 2], a) >= 1 - 1e-4:
        raise GritError(f"{where}: approach is not the +z axis of wrist_quat_wxyz (the palm normal): {fix}")
    return dict(plan)


def load_plans(path: str | Path) -> dict[str, dict[str, Any]]:
    """Plans by object or image name from a plans.json, a plan.json, or a `grit plan` output folder."""
    path = Path(path)
    if path.is_dir():
        for name in (PLANS_FILE, PLAN_FILE):
            if (path / name).exists():
                return load_plans(path / name)
        raise GritError(
            f"{path} holds neither {PLANS_FILE} nor {PLAN_FILE}: run grit plan, or check the path"
        )
    if not path.exists():
        raise GritError(f"plan file {path} does not exist: run grit plan, or check the path")
    data = read_json(path, "rerun grit plan")
    if isinstance(data, Mapping) and "plans" in data:
        if data.get("schema") != PLAN_JSON_SCHEMA:
            raise GritError(f"{path} has schema {data.get('schema')}; this grit reads {PLAN_JSON_SCHEMA}")
        if not isinstance(data["plans"], Mapping) or not data["plans"]:
            raise GritError(f"{path} holds no plans: rerun grit plan")
        return {str(k): validate_plan(v, f"{path} (plan '{k}')") for k, v in data["plans"].items()}
    plan = validate_plan(data, str(path))
    name = plan.get("name") or (Path(plan["image"]).stem if plan.get("image") else path.stem)
    return {str(name): plan}
