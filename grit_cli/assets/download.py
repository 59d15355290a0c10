"""Downloads of the YCB and the RoboCasa-Objaverse objects: resumable, checksummed, cached.

A file is fetched to `<name>.part`; an interrupted fetch resumes with an HTTP Range request. A
finished file is checked against the expected SHA-256 when one is known, else against the
server's ETag when it is a plain MD5 (S3 and the Hugging Face CDN send those), then renamed into
place and its SHA-256 recorded in `checksums.json`, so a later run re-verifies instead of
re-downloading. A checksum failure deletes the partial file and names the URL.

YCB: the 30 objects of the paper's training set, `<base>/google/<id>_google_16k.tgz`, unpacked to
`<id>/google_16k/textured.obj` with a manifest of categories and masses (YCB's object list).
Objaverse: a uid/category list (`read_registry`) resolved through Objaverse's
`object-paths.json.gz` index into GLB files, kept in the `objaverse` package's own cache
layout (`objaverse._VERSIONED_PATH`), so objects fetched by `objaverse.load_objects` are reused.
"""

from __future__ import annotations

import csv
import gzip
import hashlib
import json
import os
import re
import tarfile
import urllib.error
import urllib.request
from pathlib import Path

from grit_cli import console
from grit_cli.artifacts import sha256_file, write_json_atomic
from grit_cli.assets.robocasa import paper_category
from grit_cli.errors import GritError, WorkFailed

YCB_BASE_URL = "https://ycb-benchmarks.s3.amazonaws.com/data"
OBJAVERSE_BASE_URL = "https://huggingface.co/datasets/allenai/objaverse/resolve/main"
CHUNK = 1 << 16

# The paper's 30 training objects: YCB id -> (category, mass in kg from YCB's object list).
YCB_OBJECTS = {
    "002_master_chef_can": ("packed_goods_drink_bread", 0.414),
    "003_cracker_box": ("packed_goods_drink_bread", 0.411),
    "004_sugar_box": ("packed_goods_drink_bread", 0.514),
    "005_tomato_soup_can": ("packed_goods_drink_bread", 0.349),
    "006_mustard_bottle": ("packed_goods_drink_bread", 0.603),
    "007_tuna_fish_can": ("packed_goods_drink_bread", 0.171),
    "008_pudding_box": ("packed_goods_drink_bread", 0.187),
    "009_gelatin_box": ("packed_goods_drink_bread", 0.097),
    "010_potted_meat_can": ("packed_goods_drink_bread", 0.370),
    "011_banana": ("fruit_vegetable", 0.066),
    "012_strawberry": ("fruit_vegetable", 0.018),
    "013_apple": ("fruit_vegetable", 0.068),
    "019_pitcher_base": ("household_utensil_tool", 0.178),
    "021_bleach_cleanser": ("packed_goods_drink_bread", 1.131),
    "024_bowl": ("household_utensil_tool", 0.147),
    "025_mug": ("household_utensil_tool", 0.118),
    "029_plate": ("household_utensil_tool", 0.279),
    "031_spoon": ("household_utensil_tool", 0.030),
    "035_power_drill": ("household_utensil_tool", 0.895),
    "036_wood_block": ("other", 0.729),
    "037_scissors": ("household_utensil_tool", 0.082),
    "040_large_marker": ("household_utensil_tool", 0.016),
    "043_phillips_screwdriver": ("household_utensil_tool", 0.097),
    "048_hammer": ("household_utensil_tool", 0.665),
    "051_large_clamp": ("household_utensil_tool", 0.125),
    "052_extra_large_clamp": ("household_utensil_tool", 0.202),
    "056_tennis_ball": ("other", 0.058),
    "061_foam_brick": ("other", 0.028),
    "062_dice": ("other", 0.005),
    "077_rubiks_cube": ("other", 0.094),
}


class DownloadError(Exception):
    """One file could not be fetched or verified."""


def _cache_root(download_dir: str | Path | None, source: str) -> Path:
    if download_dir:
        return Path(download_dir)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "grit" / source


def _load_checksums(folder: Path) -> dict[str, str]:
    p = folder / "checksums.json"
    try:
        return json.loads(p.read_text()) if p.exists() else {}
    except json.JSONDecodeError:
        return {}


def fetch(url: str, dest: Path, sha256: str | None = None, timeout: float = 60.0) -> Path:
    """Download `url` to `dest`, resuming a partial download and verifying it (DownloadError)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    record = _load_checksums(dest.parent)
    if dest.exists():
        known = sha256 or record.get(dest.name)
        if known is None or sha256_file(dest) == known:
            return dest
        console.warn(f"{dest} does not match its recorded checksum: downloading it again")
        dest.unlink()
    part = dest.with_name(dest.name + ".part")
    have = part.stat().st_size if part.exists() else 0
    req = urllib.request.Request(url, headers={"Range": f"bytes={have}-"} if have else {})
    try:
        resp = urllib.request.urlopen(req, timeout=timeout)
    except urllib.error.HTTPError as e:
        if e.code == 416 and have:  # the partial file is already complete
            part.unlink()
            return fetch(url, dest, sha256, timeout)
        raise DownloadError(f"{url} answered HTTP {e.code} {e.reason}") from e
    except (urllib.error.URLError, OSError) as e:
        raise DownloadError(f"{url} could not be reached ({getattr(e, 'reason', e)})") from e
    with resp:
        resumed = have > 0 and resp.status == 206
        length = resp.headers.get("Content-Length")
        total = int(length) + (have if resumed else 0) if length is not None else None
        etag = (resp.headers.get("ETag") or "").strip('"W/')
        try:
            with open(part, "ab" if resumed else "wb") as f:
                while block := resp.read(CHUNK):
                    f.write(block)
        except OSError as e:  # a dropped connection: keep the part for the next run to resume
            raise DownloadError(
                f"{url} broke off after {part.stat().st_size} bytes ({e}); rerun to resume"
            ) from e
    size = part.stat().st_size
    if total is not None and size != total:
        raise DownloadError(f"{url} ended after {size} of {total} bytes; rerun to resume")
    digest = sha256_file(part)
    if sha256 and digest != sha256:
        part.unlink()
        raise DownloadError(f"{url} failed its SHA-256 check (got {digest[:12]}…, expected {sha256[:12]}…)")
    if not sha256 and re.fullmatch(r"[0-9a-f]{32}", etag):
        h = hashlib.md5()
        with open(part, "rb") as f:
            while block := f.read(1 << 20):
                h.update(block)
        if h.hexdigest() != etag:
            part.unlink()
            raise DownloadError(f"{url} failed its MD5 check against the server's ETag")
    os.replace(part, dest)
    record = _load_checksums(dest.parent)
    record[dest.name] = digest
    write_json_atomic(dest.parent / "checksums.json", record)
    return dest


# ----------------------------------------------------------------------------- YCB


def ycb_url(base_url: str, ycb_id: str) -> str:
    """URL of one object's Google 16k scan archive."""
    return f"{base_url.rstrip('/')}/google/{ycb_id}_google_16k.tgz"


def fetch_ycb(download_dir, base_url: str = YCB_BASE_URL, only=()) -> Path:
    """Download and unpack the paper's 30 YCB objects; returns the folder to build from."""
    root = _cache_root(download_dir, "ycb")
    models = root / "models"
    ids = [i for i in YCB_OBJECTS if not only or i in only]
    failures = []
    with console.progress("download ycb", len(ids)) as advance:
        for i in ids:
            try:
                archive = fetch(ycb_url(base_url, i), root / "archives" / f"{i}_google_16k.tgz")
                if not (models / i / "google_16k").is_dir():
                    _unpack(archive, models)
            except DownloadError as e:
                failures.append(str(e))
            advance(1, i)
    if len(failures) == len(ids):
        raise WorkFailed(
            f"no YCB object could be downloaded ({failures[0]}); check the network or --base-url"
        )
    for f in failures:
        console.warn(f)
    entries = [
        {"name": i.split("_", 1)[1], "file": i, "category": c, "mass_kg": m}
        for i, (c, m) in YCB_OBJECTS.items()
        if (models / i).is_dir()
    ]
    write_json_atomic(
        models / "manifest.json", {"source": "YCB object set, Google 16k scans", "objects": entries}
    )
    return models


def _unpack(archive: Path, into: Path) -> None:
    into.mkdir(parents=True, exist_ok=True)
    try:
        with tarfile.open(archive) as t:
            t.extractall(into, filter="data")
    except (tarfile.TarError, OSError) as e:
        archive.unlink(missing_ok=True)
        raise DownloadError(
            f"{archive.name} is not a valid archive ({e}); it was removed, rerun to fetch it"
        ) from e


# ----------------------------------------------------------------------------- Objaverse


def read_registry(path: str | Path) -> list[tuple[str, str]]:
    """(uid, RoboCasa category) pairs from a registry file.

    JSON in the shape of RoboCasa's registry, category -> uids, optionally under "objaverse":
    {"objaverse": {"apple": ["8f3a…", …], "knife": […]}}; or a CSV with columns uid,category.
    """
    path = Path(path)
    if not path.is_file():
        raise GritError(f"registry {path} does not exist: pass --registry a JSON or CSV uid/category list")
    try:
        if path.suffix.lower() == ".csv":
            with open(path, newline="") as f:
                rows = [(r["uid"].strip(), r["category"].strip()) for r in csv.DictReader(f)]
        else:
            data = json.loads(path.read_text())
            data = data.get("objaverse", data)
            rows = [(uid, cat) for cat, uids in data.items() for uid in uids]
    except (KeyError, AttributeError, TypeError, json.JSONDecodeError, UnicodeDecodeError) as e:
        raise GritError(
            f"registry {path} is not a category -> uids JSON nor a uid,category CSV ({e.__class__.__name__})"
        ) from e
    return [(u[:-4] if u.endswith(".glb") else u, c) for u, c in rows if u]


def objaverse_cache() -> Path:
    """The objaverse package's download folder."""
    import objaverse

    return Path(objaverse._VERSIONED_PATH)


def fetch_objaverse(registry, download_dir=None, base_url: str = OBJAVERSE_BASE_URL) -> Path:
    """Download the registry's objects of the paper's categories; returns the folder to build from."""
    entries = read_registry(registry)
    root = Path(download_dir) if download_dir else objaverse_cache()
    keep = [(u, c, p) for u, c in entries if (p := paper_category(c)) is not None]
    if len(keep) < len(entries):
        console.log(f"{len(entries) - len(keep)} registry objects are outside the paper's three categories")
    if not keep:
        raise GritError(f"registry {registry} holds no object of the paper's three categories")
    base = base_url.rstrip("/")
    try:
        index_file = fetch(f"{base}/object-paths.json.gz", root / "object-paths.json.gz")
        with gzip.open(index_file, "rb") as f:
            index = json.load(f)
    except (DownloadError, OSError, json.JSONDecodeError) as e:
        raise WorkFailed(f"the Objaverse index could not be fetched ({e})") from e
    entries_out, failures = [], []
    with console.progress("download objaverse", len(keep)) as advance:
        for uid, cat, paper in keep:
            rel = index.get(uid)
            if rel is None:
                failures.append(f"uid {uid} ({cat}) is not in the Objaverse index")
            else:
                try:
                    glb = fetch(f"{base}/{rel}", root / rel)
                    entries_out.append(
                        {
                            "name": f"{cat} {uid}",
                            "file": str(glb),
                            "key": f"{cat}_{uid[:8]}",
                            "category": paper,
                            "robocasa_category": cat,
                            "uid": uid,
                        }
                    )
                except DownloadError as e:
                    failures.append(str(e))
            advance(1, uid[:8])
    for f in failures:
        console.warn(f)
    if not entries_out:
        raise WorkFailed(f"no Objaverse object could be downloaded ({failures[0]})")
    folder = root / "robocasa"
    write_json_atomic(
        folder / "manifest.json",
        {"source": f"Objaverse, RoboCasa registry {registry}", "objects": entries_out},
    )
    return folder
