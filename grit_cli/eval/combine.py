"""`grit eval --merge` (the shards of one evaluation into one) and `grit eval --compare` (side by side)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grit_cli import console
from grit_cli.artifacts import (
    EVAL,
    atomic_dir,
    check_replaceable,
    hash_artifact,
    read_manifest,
    sha256_json,
    write_manifest,
)
from grit_cli.errors import GritError
from grit_cli.eval import paper, report
from grit_cli.eval.policies import label
from grit_cli.eval.trials import Trials, merge, read_trials, write_trials
from grit_cli.task.protocol import parse_shard

COMPARE_MARK = "compare.md"  # only a comparison folder holds it


def _read_eval(folder: Path) -> tuple[Trials, dict[str, Any]]:
    read_manifest(folder, EVAL)
    t = read_trials(folder / "trials.h5")
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise GritError(f"{folder / 'summary.json'} is not valid JSON: rerun grit eval --force") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("shard", ""), str | None):
        raise GritError(f"{folder / 'summary.json'} is not an evaluation summary: rerun grit eval --force")
    return t, summary


def run_merge(folders: Sequence[Path], out: Path | None = None, force: bool = False) -> dict[str, Any]:
    """Merge the shard folders of one `grit eval --shard i/n` run; every shard 0..n-1 exactly once."""
    folders = [Path(f) for f in folders]
    if not folders:
        raise GritError("grit eval --merge needs the shard folders: grit eval --merge DIR...")
    parts, summaries, seen = [], [], {}
    for f in folders:
        t, s = _read_eval(f)
        if not s.get("shard"):
            raise GritError(f"{f} is not a shard (it ran without --shard): merge only shard folders")
        i, n = parse_shard(s["shard"])
        if i in seen:
            raise GritError(f"{f} and {seen[i]} are both shard {s['shard']}: pass each shard once")
        seen[i] = f
        parts.append(t)
        summaries.append(s)
    ns = {parse_shard(s["shard"])[1] for s in summaries}
    if len(ns) > 1:
        raise GritError(f"the folders are shards of different splits ({sorted(ns)}): merge shards of one run")
    n = ns.pop()
    missing = sorted(set(range(n)) - set(seen))
    if missing:
        raise GritError(
            f"shard {missing[0]}/{n} is missing: run grit eval --shard {missing[0]}/{n} and pass it too"
        )
    merged = merge(parts, [str(f) for f in folders])
    first = summaries[0]
    if out is None:
        name = folders[0].name.rsplit("_shard-", 1)[0]
        out = folders[0].parent / name
    out = Path(out)
    check_replaceable(out, EVAL)
    inputs = {str(f): hash_artifact(f) for f in folders}
    timing = _merged_timing(summaries)
    extra = {
        k: first.get(k)
        for k in ("run", "policy", "object_set", "mode", "taxonomies", "protocol", "task_overrides")
    }
    extra.update(folder=str(out), shard=None, timing=timing, videos=[], merged_from=[str(f) for f in folders])
    config = {"merge": sorted(str(f) for f in folders), "summary": sha256_json(extra["protocol"])}
    with atomic_dir(out, EVAL) as tmp:
        write_trials(tmp / "trials.h5", merged)
        summary = report.summarize(merged, extra)
        summary["files"] = report.write_report(tmp, merged, summary, label(first.get("policy", {})))
        report.write_json_atomic(tmp / "summary.json", summary)
        write_manifest(
            tmp, EVAL, config, inputs, extra={"trials": len(merged), "success": summary["success"]}
        )
    console.log(f"eval: merged {len(folders)} shards, {len(merged):,} trials into {out}")
    return summary


def _merged_timing(summaries: Sequence[dict[str, Any]]) -> dict[str, Any]:
    ts = [s.get("timing", {}) for s in summaries]
    n = sum(s.get("trials", 0) for s in summaries)
    parallel = max(t.get("protocol_s", 0.0) for t in ts)
    tps = n / parallel if parallel > 0 else None
    return {
        "shards": len(ts),
        "protocol_s": parallel,
        "protocol_s_sum": sum(t.get("protocol_s", 0.0) for t in ts),
        "trials_per_s": tps,
        "paper_protocol_s_per_type": paper.TRIALS_PER_TYPE / tps if tps else None,
        "num_envs": sum(t.get("num_envs", 0) for t in ts),
        "backend": ts[0].get("backend"),
        "device": ", ".join(sorted({str(t.get("device")) for t in ts})),
        "device_name": ", ".join(sorted({str(t.get("device_name")) for t in ts})),
        "per_shard": ts,
    }


def find_eval(path: Path, objects: str | None, mode_name: str | None) -> Path:
    """An evaluation folder, or the one of a run folder for these objects and mode under evals/."""
    from grit_cli.eval.run import evals_dir

    path = Path(path)
    if (path / "trials.h5").exists():
        return path
    base = evals_dir() / path.name
    if base.is_dir():
        cands = sorted(p for p in base.iterdir() if (p / "trials.h5").exists() and "_shard-" not in p.name)
        if objects:
            cands = [p for p in cands if p.name.startswith(f"{Path(objects).name}_")]
        if mode_name:
            cands = [p for p in cands if p.name.endswith(f"_{mode_name}")]
        if len(cands) == 1:
            return cands[0]
        if len(cands) > 1:
            raise GritError(
                f"{path} has several evaluations ({', '.join(p.name for p in cands)}): pass one "
                "folder, or --objects and --taxonomy to pick"
            )
    raise GritError(
        f"{path} is neither an evaluation folder nor a run with one under {base}: run grit eval {path} first"
    )


def run_compare(
    paths: Sequence[Path], out: Path, objects: str | None = None, mode_name: str | None = None
) -> dict[str, Any]:
    """The comparison table and plots of several evaluations (GRIT, baselines, ablations) with the paper's."""
    if len(paths) < 1:
        raise GritError("grit eval --compare needs evaluation or run folders: grit eval --compare DIR...")
    check_replaceable(out, COMPARE_MARK, "comparison (compare.md)")
    runs, rows = [], []
    for p in paths:
        folder = find_eval(Path(p), objects, mode_name)
        t, s = _read_eval(folder)
        name = label(s.get("policy", {}))
        if s.get("mode") == "plan":
            name += " [planner]"
        elif s.get("mode") == "fixed":
            name += f" [{'+'.join(s.get('taxonomies', []))}]"
        runs.append((name, t))
        rows.append(
            {
                "label": name,
                "folder": str(folder),
                "success": s.get("success"),
                "trials": s.get("trials"),
                "oracle": (s.get("oracle") or {}).get("overall"),
                "finger_groups": s.get("finger_groups"),
            }
        )
    with atomic_dir(out, COMPARE_MARK) as tmp:
        text = report.write_compare(tmp, runs)
    return {"folder": str(out), "runs": rows, "table": text}
