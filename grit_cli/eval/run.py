"""`grit eval` as Python: run the protocol for a policy on an object set, merge shards, compare runs.

from grit_cli.eval import EvalOptions, run_eval
summary = run_eval(EvalOptions(run="runs/teacher", objects="ycb", taxonomy=("all",)))
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grit_cli import console, paths
from grit_cli.artifacts import (
    EVAL,
    EVAL_TRIALS,
    atomic_dir,
    check_replaceable,
    clean_stale_tmp,
    hash_artifact,
    sha256_json,
    up_to_date,
    write_manifest,
)
from grit_cli.config import resolve, to_dict
from grit_cli.errors import GritError
from grit_cli.eval import report
from grit_cli.eval.config import EvalOptions, VideoConfig
from grit_cli.eval.policies import LoadedPolicy, label, load_eval_policy
from grit_cli.eval.trials import Trials, write_trials
from grit_cli.eval.video import Recorder, check_rendering, render_frames, write_mp4
from grit_cli.task.config import TaskConfig
from grit_cli.task.protocol import make_trials, parse_shard, run_protocol, shard, world_count

MODES = ("all", "oracle")


def evals_dir() -> Path:
    return paths.home() / "evals"


def _devices(opts: EvalOptions) -> tuple[str, str]:
    cuda = torch.cuda.is_available()
    backend = opts.backend if opts.backend != "auto" else ("warp" if cuda else "cpu")
    if backend not in ("warp", "cpu"):
        raise GritError(f"unknown backend '{opts.backend}': use warp, cpu or auto")
    device = opts.device
    if device == "auto":
        device = "cuda:0" if cuda else "cpu"
    if device == "cuda":
        device = "cuda:0"
    if device.startswith("cuda") and not cuda:
        raise GritError(f"--device {device} needs a CUDA GPU and none is visible: use --device cpu")
    if backend == "cpu" and device != "cpu":
        raise GritError("the cpu backend runs on the CPU: pass --device cpu, or --backend warp for the GPU")
    return backend, device


def _mode(opts: EvalOptions) -> tuple[str, str]:
    """(mode, headline): all | fixed | plan, and whether the oracle is the headline."""
    if opts.plan is not None:
        if tuple(opts.taxonomy) not in ((), ("all",)):
            raise GritError("--plan picks each object's taxonomy: leave out --taxonomy")
        return "plan", "overall"
    tx = tuple(opts.taxonomy) or ("all",)
    if any(x in MODES for x in tx) and len(tx) > 1:
        raise GritError("--taxonomy all (or oracle) evaluates every type: pass it alone")
    if tx == ("oracle",):
        return "all", "oracle"
    return ("all", "overall") if tx == ("all",) else ("fixed", "overall")


def _select_objects(opts: EvalOptions):
    from grit_cli.assets.objectset import load_object_set

    oset = load_object_set(opts.objects).split(opts.split)
    names = list(oset.names)
    if opts.only:
        missing = [n for n in opts.only if n not in names]
        if missing:
            raise GritError(
                f"object set {oset.folder} ({opts.split}) has no object '{missing[0]}': "
                f"check --only (objects: {', '.join(names[:6])}, ...)"
            )
        names = [n for n in names if n in opts.only]
    if not names:
        raise GritError(f"object set {oset.folder} has no {opts.split} objects: use --split all")
    return oset, names


def _taxonomies(
    opts: EvalOptions, mode: str, library: list, names: list[str]
) -> tuple[list, list[list[int]]]:
    """The templates the env needs and, per object, the indices into them it is evaluated with."""
    by_slug = {t.slug: t for t in library}
    if mode == "all":
        return library, [list(range(len(library))) for _ in names]
    if mode == "fixed":
        from grit_cli.taxonomy.feix import lookup

        chosen = []
        for key in opts.taxonomy:
            slug = by_slug.get(str(key)) and str(key)
            if slug is None:
                slug = lookup(key).slug
                if slug not in by_slug:
                    raise GritError(
                        f"there is no template '{slug}' for this hand: run grit templates, "
                        "or pick one of " + ", ".join(by_slug)
                    )
            if slug not in chosen:
                chosen.append(slug)
        used = [by_slug[s] for s in chosen]
        return used, [list(range(len(used))) for _ in names]
    from grit_cli.plan import load_plans

    plans = load_plans(opts.plan)
    slugs = []
    for n in names:
        if n not in plans:
            raise GritError(
                f"{opts.plan} has no plan for object '{n}': run grit plan on the object set, "
                "or restrict the evaluation with --only"
            )
        s = plans[n]["taxonomy"]["slug"]
        if s not in by_slug:
            raise GritError(f"{opts.plan} plans '{s}' for '{n}', which has no template: run grit templates")
        slugs.append(s)
    order = [s for s in by_slug if s in set(slugs)]
    used = [by_slug[s] for s in order]
    return used, [[order.index(s)] for s in slugs]


def default_out(policy: LoadedPolicy, objects: str, mode_name: str, shard_text: str) -> Path:
    name = policy.info["name"].replace(":", "-")
    sfx = f"_shard-{shard_text.replace('/', '-of-')}" if shard_text else ""
    return evals_dir() / name / f"{Path(objects).name}_{mode_name}{sfx}"


def _mode_name(opts: EvalOptions, mode: str) -> str:
    if mode != "fixed":
        return mode
    tx = "+".join(str(x) for x in opts.taxonomy)
    return tx if len(tx) <= 48 else f"fixed-{sha256_json(list(opts.taxonomy))[:8]}"


def run_eval(opts: EvalOptions) -> dict[str, Any]:
    """Run the protocol and write trials.h5, summary.json, tables, plots (and videos); returns the summary."""
    from grit_cli.hands import load_hand
    from grit_cli.task.env import GraspEnv
    from grit_cli.taxonomy.templates import folder_for, load_templates

    t_start = time.perf_counter()
    if not opts.run:
        raise GritError("name the policy to evaluate: grit eval RUN (a run folder, or scripted:reach-close)")
    mode, headline = _mode(opts)
    shard_i, shard_n = 0, 1
    if opts.shard:
        try:
            shard_i, shard_n = parse_shard(opts.shard)
        except ValueError:
            raise GritError(
                f"--shard {opts.shard} is not of the form i/n with 0 <= i < n (e.g. 0/4)"
            ) from None
    backend, device = _devices(opts)
    if opts.video < 0 or opts.num_envs < 0:
        raise GritError("--video and --num-envs must not be negative")
    pc = opts.config.protocol
    if pc.directions < 1 or pc.trials < 1:
        raise GritError("protocol.directions and protocol.trials must be at least 1")
    oset, names = _select_objects(opts)
    policy = load_eval_policy(opts.run, device)
    task = resolve(TaskConfig, None, opts.task_set, base=policy.task) if opts.task_set else policy.task
    hand = load_hand(policy.hand)
    tfolder = Path(opts.templates or policy.templates or folder_for(hand))
    library = load_templates(hand, "all", folder=tfolder)
    if policy.trained and mode == "all":  # `all` is every type the policy learned
        missing = [s for s in policy.trained if s not in {t.slug for t in library}]
        if missing:
            raise GritError(
                f"{tfolder} has no template '{missing[0]}' that {opts.run} was trained on: "
                "pass the run's template folder with --templates"
            )
        library = [t for t in library if t.slug in set(policy.trained)]
    used, per_object = _taxonomies(opts, mode, library, names)
    lo, hi = task.reset.elevation_deg
    if not lo <= pc.elevation_deg <= hi:
        console.warn(f"protocol.elevation_deg {pc.elevation_deg} is outside the {lo}-{hi} degrees the policy "
                     "was trained with (task.reset.elevation_deg)")  # fmt: skip
    untrained = [t.slug for t in used if policy.trained and t.slug not in policy.trained]
    if untrained:
        console.warn(f"{opts.run} was not trained on {', '.join(untrained)}: evaluating them anyway")
    full = make_trials(per_object, pc)
    trials = shard(full, shard_i, shard_n) if opts.shard else full
    if len(trials["index"]) == 0:
        raise GritError(f"shard {opts.shard} holds no trials ({len(full['index'])} in all): use fewer shards")
    out = (
        Path(opts.out) if opts.out else default_out(policy, opts.objects, _mode_name(opts, mode), opts.shard)
    )
    config = {
        "options": {k: v for k, v in to_dict(opts).items() if k not in ("force", "out", "config")},
        "eval": to_dict(opts.config),
        "task": to_dict(task),
        "mode": mode,
        "templates": [t.slug for t in used],
        "objects": names,
    }
    inputs = {
        "policy": policy.hash,
        str(oset.folder): hash_artifact(oset.folder),
        str(tfolder): hash_artifact(tfolder),
    }
    if opts.plan is not None:
        inputs[str(opts.plan)] = hash_artifact(opts.plan)
    clean_stale_tmp(out.parent)
    check_replaceable(out, EVAL)
    if not opts.force and up_to_date(out, EVAL, config, inputs):
        summary = json.loads((out / "summary.json").read_text())
        console.log(f"eval: {out} is up to date (use --force to run it again)")
        return {**summary, "skipped": True}
    if opts.video:
        check_rendering()

    # the env holds only the objects of this shard; trial rows index into it
    env_objects = np.unique(trials["object"])
    env_index = {int(o): k for k, o in enumerate(env_objects)}
    run_rows = dict(trials)
    run_rows["object"] = np.array([env_index[int(o)] for o in trials["object"]], np.int64)
    cap = pc.max_envs_gpu if backend == "warp" else pc.max_envs_cpu
    n_obj = len(env_objects)
    W = opts.num_envs or world_count(n_obj, len(trials["index"]), cap)
    if W < n_obj:
        raise GritError(
            f"--num-envs {W} is fewer than the {n_obj} objects to evaluate: every object needs a world "
            f"(use --num-envs {n_obj} or more, or --shard)"
        )
    # trial starts are keyed by the protocol seed and the trial's index, so a shard runs its trials as
    # the unsharded evaluation does
    seed = pc.seed
    if opts.video > W:
        console.warn(f"--video {opts.video}: only {W} worlds, so {W} videos (one trial of each)")
    assets = [oset[names[int(o)]] for o in env_objects]
    console.log(
        f"eval: {policy.info['name']} on {len(env_objects)} objects of {oset.name}, mode {mode}, "
        f"{len(used)} taxonomies, {len(trials['index']):,} trials, {W} worlds ({backend} on {device})"
    )
    t0 = time.perf_counter()
    env = GraspEnv(hand, used, assets, cfg=task, num_envs=W, backend=backend, device=device, seed=seed)
    build_s = time.perf_counter() - t0
    recorder = Recorder(range(min(opts.video, W))) if opts.video else None
    with console.progress("eval", len(trials["index"])) as advance:
        res = run_protocol(env, policy.policy, run_rows, pc, seed, progress=advance, recorder=recorder)
    cols = res.columns
    cols["object"] = trials["object"]
    cat_names = sorted({oset.category(n) for n in names})
    cols["category"] = np.array([cat_names.index(oset.category(names[int(o)])) for o in trials["object"]])
    names_lists = {
        "objects": names,
        "categories": cat_names,
        "taxonomies": [t.slug for t in used],
        "taxonomy_names": [t.name for t in used],
        "feix_ids": [t.feix_id for t in used],
        "finger_groups": [t.finger_group for t in used],
    }
    rule = {
        "height": task.episode.success_height,
        "hold": task.episode.success_hold,
        "tau_eval": task.reward.tau_eval,
    }
    attrs = {
        "run": policy.info["run"],
        "object_set": oset.name,
        "mode": mode,
        "headline": headline,
        "protocol": to_dict(pc),
        "shard": opts.shard or "",
        "policy": _short(policy.info),
        "task": to_dict(task),
        "success_rule": rule,
    }
    result = Trials(cols, names_lists, attrs)
    timing = _timing(res, build_s, backend, device, env)
    with atomic_dir(out, EVAL) as tmp:
        write_trials(tmp / EVAL_TRIALS, result)
        videos = _videos(tmp, env, recorder, result, run_rows, opts.config.video) if recorder else []
        timing["wall_s"] = time.perf_counter() - t_start
        extra = {
            "folder": str(out),
            "run": policy.info["run"],
            "policy": _short(policy.info),
            "object_set": oset.name,
            "mode": mode,
            "taxonomies": [t.slug for t in used],
            "shard": opts.shard or None,
            "protocol": to_dict(pc),
            "timing": timing,
            "videos": videos,
            "task_overrides": list(opts.task_set),
        }
        summary = report.summarize(result, extra)
        files = report.write_report(tmp, result, summary, label(policy.info))
        summary["files"] = files
        report.write_json_atomic(tmp / "summary.json", summary)
        write_manifest(
            tmp, EVAL, config, inputs, extra={"trials": len(result), "success": summary["success"]}
        )
    return summary


def _short(info: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in info.items() if k != "task"}


def _timing(res, build_s: float, backend: str, device: str, env) -> dict[str, Any]:
    from grit_cli.eval import paper

    n = len(res.columns["index"])
    tps = n / res.seconds if res.seconds > 0 else float("nan")
    name = torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"
    return {
        "backend": backend,
        "device": device,
        "device_name": name,
        "num_envs": res.num_envs,
        "env_build_s": build_s,
        "protocol_s": res.seconds,
        "env_steps": res.env_steps,
        "world_steps_per_s": res.env_steps * res.num_envs / res.seconds if res.seconds > 0 else None,
        "trials_per_s": tps,
        "paper_protocol_s_per_type": paper.TRIALS_PER_TYPE / tps if tps > 0 else None,
        "failed_worlds": int(env.n_failed),
    }


def _videos(folder: Path, env, recorder: Recorder, t: Trials, rows: dict, cfg: VideoConfig) -> list[dict]:
    from grit_cli.sim.backend import object_model

    vdir = folder / "videos"
    vdir.mkdir(exist_ok=True)
    dt = env.cfg.episode.control_dt
    fps = cfg.fps or 1.0 / dt
    pos = {int(i): k for k, i in enumerate(t["index"])}
    out = []
    with console.progress("videos", len(recorder.worlds)) as advance:
        for w, r, frames in zip(recorder.worlds, recorder.rows, recorder.frames, strict=True):
            if r < 0 or not frames:
                advance()
                continue
            k = pos[int(rows["index"][r])]
            obj, tax = t.names["objects"][t["object"][k]], int(t["taxonomy"][k])
            tname, fid = t.names["taxonomy_names"][tax], t.names["feix_ids"][tax]
            d, tr = int(t["direction"][k]), int(t["trial"][k])
            outcome = "success" if t["success"][k] else "failed"
            az = np.degrees(t["azimuth"][k])
            head = f"{tname} (Feix {fid})" if fid is not None else tname
            line2 = f"{obj}  |  direction {d} ({az:.0f} deg)  |  trial {tr}"

            def captions(
                i, head=head, line2=line2, outcome=outcome, n=len(frames), lift=float(t["lift_height"][k])
            ):
                last = f"  |  {outcome}, lifted {100 * lift:.1f} cm" if i >= n - 1 else ""
                return [head, line2, f"t = {i * dt:.2f} s{last}"]

            model = object_model(env.scene.master, env.scene.fields, int(env.world_object[w]))
            images = render_frames(model, frames, cfg, captions)
            name = f"{len(out):02d}_{obj}_{t.names['taxonomies'][tax]}_dir{d}_trial{tr}.mp4"
            write_mp4(vdir / name, images, fps)
            out.append(
                {
                    "file": f"videos/{name}",
                    "object": obj,
                    "taxonomy": t.names["taxonomies"][tax],
                    "direction": d,
                    "trial": tr,
                    "success": bool(t["success"][k]),
                    "frames": len(images),
                    "caption": f"{head}, {line2}, {outcome}",
                }
            )
            advance()
    return out
