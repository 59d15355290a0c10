"""`grit templates`: write, check, extend and draw the grasp templates of a hand.

run_templates(TemplatesOptions())                      # taxonomies/shadow_hand/*.json + manifest
run_templates(TemplatesOptions(check=True))            # fails when files differ or break a rule
run_templates(TemplatesOptions(add=(Path("g.toml"),))) # a custom grasp, validated the same way
run_templates(TemplatesOptions(render=Path("sheet.png")))
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from grit_cli import artifacts, console, paths
from grit_cli.artifacts import TEMPLATES
from grit_cli.errors import GritError, WorkFailed
from grit_cli.hands import DEFAULT_HAND, HandDescription, load_hand
from grit_cli.hands.registry import grasps_file
from grit_cli.taxonomy import feix
from grit_cli.taxonomy import templates as tpl
from grit_cli.taxonomy.definitions import builtin_definitions, definitions_hash, read_custom

ATOL_Q = 1e-4  # rad: --check tolerance on q_ref (files keep 4 decimals)
ATOL_PN = 1e-5  # m and unit: --check tolerance on p and n (forward kinematics on another machine)


@dataclasses.dataclass(frozen=True)
class TemplatesOptions:
    hand: str = DEFAULT_HAND
    """Hand name (grit_cli/hands/<name>/) or the path of a hand description file."""
    out: Path | None = None
    """Folder holding <hand>/ with the template files (default: taxonomies, under GRIT_HOME if set)."""
    check: bool = False
    """Write nothing; fail when the files differ from what the package would write or break a rule."""
    render: Path | None = None
    """Draw every template (custom ones too) into this PNG contact sheet."""
    add: tuple[Path, ...] = ()
    """Custom grasp files (TOML or JSON definitions, or template JSON) to validate and add."""
    force: bool = False
    """Rewrite the templates even if the definitions and the hand are unchanged."""


def run_templates(opts: TemplatesOptions) -> dict[str, Any]:
    """Run the stage; returns the summary that `grit templates --json` prints."""
    if opts.render is not None:
        from grit_cli.taxonomy import render  # noqa: F401  (first, so that MuJoCo renders offscreen)
    for f in opts.add:  # before anything is written
        if not Path(f).is_file():
            what = "a folder" if Path(f).is_dir() else "missing"
            raise GritError(f"--add {f} is {what}: give a grasp definition file (.toml or .json)")
    if opts.render is not None and Path(opts.render).is_dir():
        raise GritError(f"--render {opts.render} is a folder: give the contact sheet's file name (.png)")
    hand = load_hand(opts.hand)
    folder = tpl.folder_for(hand, opts.out if opts.out is not None else paths.taxonomies_dir())
    artifacts.clean_stale_tmp(folder)
    defs = builtin_definitions(hand)
    summary: dict[str, Any] = {"hand": hand.name, "folder": str(folder)}
    if opts.check:
        if opts.add:
            raise GritError("--check writes nothing, so it cannot --add; run them one at a time")
        summary.update(check(hand, folder, defs))
    else:
        summary.update(write(hand, folder, defs, opts.force))
        if opts.add:
            summary["added"] = [add(hand, folder, f) for f in opts.add]
            _write_manifest(hand, folder, defs)
    if opts.render is not None:
        ts = tpl.load_templates(hand, folder=folder)
        with console.progress("drawing templates", len(ts)) as advance:
            render.contact_sheet(hand, ts, opts.render, progress=advance)
        summary["contact_sheet"] = str(opts.render)
        if not opts.check and _inside(opts.render, folder):
            _write_manifest(hand, folder, defs)
    return summary


# ----------------------------------------------------------------------------- write


def _config(hand: HandDescription, defs) -> dict[str, Any]:
    return {"hand": hand.name, "definitions": definitions_hash(defs), "schema": tpl.SCHEMA}


def _inputs(hand: HandDescription) -> dict[str, str]:
    # Machine-independent keys, so a committed manifest stays valid on another checkout.
    out = {f"hand/{hand.name}.toml": artifacts.sha256_file(hand.path)}
    for f in hand.source_files():
        out[f"mjcf/{f.name}"] = artifacts.sha256_file(f)
    return out


def _write_manifest(hand: HandDescription, folder: Path, defs) -> None:
    extra: dict[str, Any] = {"display_name": hand.display_name, "templates": _slugs(folder)}
    if hand.menagerie:
        import mujoco_menagerie

        extra["menagerie"] = {
            "robot": hand.menagerie,
            "entry": hand.entry,
            "commit": mujoco_menagerie.commit(),
        }
    artifacts.write_manifest(folder, TEMPLATES, _config(hand, defs), _inputs(hand), extra)


def _slugs(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.json") if p.name != artifacts.MANIFEST_NAME)


def build_all(hand: HandDescription, defs) -> list[tpl.Template]:
    """Templates from the package's definitions, each validated (a failure is a package bug)."""
    import mujoco

    model = hand.model()
    data = mujoco.MjData(model)
    out = []
    with console.progress(f"templates for {hand.name}", len(defs) or None) as advance:
        for d in defs:
            t = tpl.build(hand, d, f"definition of Feix type {d.feix_id} in {grasps_file(hand.path)}")
            found = tpl.problems(t, hand, model, data)
            if found:
                raise WorkFailed(f"the package's template {t.slug} for {hand.name} is invalid: {found[0]}")
            out.append(t)
            advance(1, t.slug)
    dups = tpl.near_duplicates(out)
    if dups:
        a, b, dq = dups[0]
        raise WorkFailed(f"the package's templates {a} and {b} are nearly identical ({dq:.2f} rad apart)")
    return out


def write(hand: HandDescription, folder: Path, defs, force: bool) -> dict[str, Any]:
    """Write the built-in templates and the manifest unless the files already hold exactly that."""
    config, inputs = _config(hand, defs), _inputs(hand)
    ts = build_all(hand, defs)  # cheap, and the only way to know that the package's output is unchanged
    texts = {t.slug: tpl.dumps(t.to_json(hand)) for t in ts}
    same = all(_read(folder / f"{slug}.json") == text for slug, text in texts.items())
    if not force and same and artifacts.up_to_date(folder, TEMPLATES, config, inputs):
        console.log(f"{folder} is up to date (use --force to rewrite it)")
        return {"written": 0, "skipped": True, "templates": len(_slugs(folder))}
    if not ts:
        console.log(f"grit has no built-in templates for {hand.name}: add your grasps with --add FILE")
    folder.mkdir(parents=True, exist_ok=True)
    builtin = {t.slug for t in ts}
    for slug, text in texts.items():
        artifacts.write_text_atomic(folder / f"{slug}.json", text)
    for p in folder.glob("*.json"):  # a built-in type no longer defined (custom files stay)
        if p.stem in feix.BY_SLUG and p.stem not in builtin and not _is_custom(p):
            p.unlink()
    _write_manifest(hand, folder, defs)
    if ts:
        console.log(f"wrote {len(ts)} templates for {hand.display_name} to {folder}")
    return {"written": len(ts), "skipped": False, "templates": len(_slugs(folder))}


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except OSError:
        return None


def _is_custom(path: Path) -> bool:
    try:
        return bool(json.loads(path.read_text()).get("custom"))
    except (OSError, ValueError, AttributeError):
        return False


def add(hand: HandDescription, folder: Path, path: Path) -> str:
    """Validate a user's custom grasp file and write it into the folder as <slug>.json."""
    import mujoco

    path = Path(path)
    if not folder.is_dir():
        raise GritError(f"there are no templates in {folder} to add to: run grit templates first")
    model, data = hand.model(), mujoco.MjData(hand.model())
    if path.suffix == ".json" and _looks_like_template(path):
        t = tpl.read(path, hand)
        if not t.custom:
            raise GritError(f'template {path} is not marked custom: set "custom": true, with its own name')
        ts = [t]
    else:
        ts = [tpl.build(hand, d, f"custom grasp file {path}") for d in read_custom(path, hand)]
    names = []
    for t in ts:
        found = tpl.problems(t, hand, model, data)
        if found:
            more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
            raise GritError(f"custom grasp {t.name} in {path} is invalid: {found[0]}{more}; fix q_ref or b")
        target = folder / f"{t.slug}.json"
        if target.exists() and not _is_custom(target):
            raise GritError(f"{target} is a package template; give the custom grasp in {path} another name")
        others = [f for f in sorted(folder.glob("*.json")) if f.stem not in (t.slug, "manifest")]
        existing = [tpl.read(f, hand) for f in others]
        dups = tpl.near_duplicates([*existing, t])
        if dups:
            a, b, dq = dups[0]
            raise GritError(
                f"custom grasp {t.name} in {path} nearly duplicates {a if b == t.slug else b} "
                f"({dq:.2f} rad apart, same links): change its q_ref or b"
            )
        tpl.write(dataclasses.replace(t, path=None), hand, target)
        console.log(f"added custom grasp {t.name} as {target}")
        names.append(t.slug)
    return ", ".join(names)


def _looks_like_template(path: Path) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "p" in data and "schema" in data


def _inside(path: Path, folder: Path) -> bool:
    try:
        Path(path).resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False


# ----------------------------------------------------------------------------- check


def check(hand: HandDescription, folder: Path, defs) -> dict[str, Any]:
    """Compare the folder with what the package would write and apply every rule to every file."""
    import mujoco

    if not folder.is_dir() or (defs and not _slugs(folder)):
        raise WorkFailed(f"there are no templates in {folder}: run grit templates")
    issues: list[str] = []
    expected = {t.slug: t.to_json(hand) for t in build_all(hand, defs)} if defs else {}
    for slug, want in expected.items():
        f = folder / f"{slug}.json"
        if not f.exists():
            issues.append(f"{f} is missing")
            continue
        try:
            have = json.loads(f.read_text())
        except ValueError:
            issues.append(f"{f} is not valid JSON")
            continue
        diff = _differs(want, have)
        if diff:
            issues.append(f"{f} differs from what the package writes ({diff})")
    model = hand.model()
    data = mujoco.MjData(model)
    loaded = []
    for f in sorted(folder.glob("*.json")):
        if f.name == artifacts.MANIFEST_NAME:
            continue
        try:
            t = tpl.read(f, hand)
        except GritError as e:
            issues.append(e.message)
            continue
        if f.stem != t.slug:
            issues.append(f"{f} holds template '{t.slug}', not '{f.stem}'")
        if not t.custom and t.slug not in expected:
            issues.append(f"{f} is not a package template and not marked custom")
        issues += [f"{f.name}: {p}" for p in tpl.problems(t, hand, model, data)]
        loaded.append(t)
    issues += [f"{a} and {b} are nearly identical ({dq:.2f} rad)" for a, b, dq in tpl.near_duplicates(loaded)]
    try:
        m = artifacts.read_manifest(folder, TEMPLATES)
        stale = artifacts.verify_outputs(folder, m)
        if stale:
            issues.append(f"{folder / stale[0]} changed since the manifest was written")
        if m.config != _config(hand, defs) or m.inputs != _inputs(hand):
            issues.append(f"{folder / artifacts.MANIFEST_NAME} is from other definitions or hand model")
    except GritError as e:
        issues.append(e.message)
    result = {"checked": len(loaded), "problems": issues, "ok": not issues}
    if issues:
        for i in issues[1:9]:  # the first one is the error's sentence
            console.warn(i)
        if len(issues) > 9:
            console.warn(f"... and {len(issues) - 9} more")
        if console.mode.json:
            console.result(result)
        more = f" (and {len(issues) - 1} more)" if len(issues) > 1 else ""
        raise WorkFailed(f"{folder} fails the template check: {issues[0]}{more}; run grit templates")
    console.log(f"{len(loaded)} templates in {folder} match the package and pass every rule")
    return result


def _differs(want: Any, have: Any, key: str = "") -> str:
    """The first key where two template JSON values differ (numbers within tolerance), or ''."""
    if isinstance(want, dict):
        if not isinstance(have, dict) or set(want) != set(have):
            return key or "keys"
        for k in want:
            d = _differs(want[k], have[k], k if not key else key)
            if d:
                return d
        return ""
    if isinstance(want, list):
        if not isinstance(have, list) or len(want) != len(have):
            return key
        return next((d for w, h in zip(want, have, strict=True) if (d := _differs(w, h, key))), "")
    if isinstance(want, bool) or not isinstance(want, int | float):
        return "" if want == have else key
    if isinstance(have, bool) or not isinstance(have, int | float):
        return key
    tol = ATOL_Q if key == "q_ref" else ATOL_PN
    return "" if abs(want - have) <= tol else key
