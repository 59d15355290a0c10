"""Downloaders against a real HTTP server on 127.0.0.1: URLs, resume, checksums, label mapping."""

from __future__ import annotations

import gzip
import hashlib
import http.server
import io
import json
import tarfile
import threading
from pathlib import Path

import pytest
import trimesh


class _Server:
    """Serves `files` (URL path -> bytes) with Range support and an MD5 ETag, and logs requests."""

    def __init__(self):
        self.files: dict[str, bytes] = {}
        self.etags: dict[str, str] = {}
        self.requests: list[tuple[str, str | None]] = []
        self.truncate: dict[str, int] = {}  # path -> bytes sent before the connection drops
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_GET(self):
                rng = self.headers.get("Range")
                server.requests.append((self.path, rng))
                body = server.files.get(self.path)
                if body is None:
                    self.send_error(404)
                    return
                start = int(rng.split("=")[1].split("-")[0]) if rng else 0
                if start >= len(body):
                    self.send_error(416)
                    return
                self.send_response(206 if rng else 200)
                if rng:
                    self.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
                self.send_header("Content-Length", str(len(body) - start))
                self.send_header("ETag", f'"{server.etags.get(self.path, hashlib.md5(body).hexdigest())}"')
                self.end_headers()
                cut = server.truncate.pop(self.path, None)
                self.wfile.write(body[start:cut] if cut is not None else body[start:])

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()


@pytest.fixture
def server():
    s = _Server()
    yield s
    s.httpd.shutdown()
    s.httpd.server_close()


def test_fetch_resumes_a_partial_download(server, tmp_path):
    from grit_cli.assets.download import fetch

    body = bytes(range(256)) * 400
    server.files["/data/blob.bin"] = body
    dest = tmp_path / "blob.bin"
    (tmp_path / "blob.bin.part").write_bytes(body[:10000])
    fetch(f"{server.url}/data/blob.bin", dest)
    assert dest.read_bytes() == body
    assert server.requests[-1] == ("/data/blob.bin", "bytes=10000-")
    assert (
        json.loads((tmp_path / "checksums.json").read_text())["blob.bin"] == hashlib.sha256(body).hexdigest()
    )
    # present and verified: no request at all
    n = len(server.requests)
    fetch(f"{server.url}/data/blob.bin", dest)
    assert len(server.requests) == n


def test_fetch_broken_connection_then_resume(server, tmp_path):
    from grit_cli.assets.download import DownloadError, fetch

    body = b"x" * 50000 + b"y" * 50000
    server.files["/f.bin"] = body
    server.truncate["/f.bin"] = 30000
    with pytest.raises(DownloadError, match="rerun to resume"):
        fetch(f"{server.url}/f.bin", tmp_path / "f.bin")
    assert (tmp_path / "f.bin.part").stat().st_size == 30000
    fetch(f"{server.url}/f.bin", tmp_path / "f.bin")
    assert (tmp_path / "f.bin").read_bytes() == body
    assert server.requests[-1][1] == "bytes=30000-"


def test_fetch_checksum_failures(server, tmp_path):
    from grit_cli.assets.download import DownloadError, fetch

    server.files["/a.bin"] = b"hello world" * 100
    server.etags["/a.bin"] = hashlib.md5(b"something else").hexdigest()
    with pytest.raises(DownloadError, match="MD5"):
        fetch(f"{server.url}/a.bin", tmp_path / "a.bin")
    assert not (tmp_path / "a.bin").exists() and not (tmp_path / "a.bin.part").exists()
    server.files["/b.bin"] = b"payload"
    with pytest.raises(DownloadError, match="SHA-256"):
        fetch(f"{server.url}/b.bin", tmp_path / "b.bin", sha256="0" * 64)
    with pytest.raises(DownloadError, match="HTTP 404"):
        fetch(f"{server.url}/nothing", tmp_path / "c.bin")


def _tgz(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as t:
        for name, data in members.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
    return buf.getvalue()


def _box_obj(size=(0.02, 0.02, 0.02)) -> bytes:
    return trimesh.creation.box(size).export(file_type="obj").encode()


def test_ycb_urls_layout_and_manifest(server, tmp_path):
    from grit_cli.assets.download import YCB_BASE_URL, YCB_OBJECTS, fetch_ycb, ycb_url
    from grit_cli.assets.sources import scan_folder

    assert len(YCB_OBJECTS) == 30
    assert ycb_url(YCB_BASE_URL, "062_dice") == (
        "https://ycb-benchmarks.s3.amazonaws.com/data/google/062_dice_google_16k.tgz"
    )
    server.files["/data/google/062_dice_google_16k.tgz"] = _tgz(
        {"062_dice/google_16k/textured.obj": _box_obj()}
    )
    models = fetch_ycb(tmp_path, f"{server.url}/data", only=("062_dice",))
    assert (models / "062_dice" / "google_16k" / "textured.obj").exists()
    sources, missing = scan_folder(models)
    assert not missing and [s.name for s in sources] == ["062_dice"]
    assert sources[0].category == "other" and sources[0].mass == pytest.approx(0.005)


def test_ycb_nothing_reachable_is_work_failed(tmp_path):
    from grit_cli.assets.download import fetch_ycb
    from grit_cli.errors import WorkFailed

    with pytest.raises(WorkFailed, match="no YCB object could be downloaded"):
        fetch_ycb(tmp_path, "http://127.0.0.1:9", only=("062_dice",))


def test_robocasa_label_mapping():
    from grit_cli.assets.robocasa import expected_counts, paper_category

    assert paper_category("apple") == "fruit_vegetable"
    assert paper_category("lemon") == "fruit_vegetable"  # RoboCasa types lemons as vegetables
    assert paper_category("knife") == "household_utensil_tool"
    assert paper_category("rolling_pin") == "household_utensil_tool"
    assert paper_category("milk") == "packed_goods_drink_bread"  # dairy and drink
    assert paper_category("baguette") == "packed_goods_drink_bread"
    assert paper_category("bowl") is None and paper_category("sponge") is None
    assert paper_category("not_a_category") is None
    counts = expected_counts()
    assert counts == {"fruit_vegetable": 237, "household_utensil_tool": 99, "packed_goods_drink_bread": 249}


def test_objaverse_registry_download(server, tmp_path):
    from grit_cli.assets.download import fetch_objaverse, read_registry
    from grit_cli.assets.sources import scan_folder

    uids = {"apple": "a" * 32, "bowl": "b" * 32, "knife": "c" * 32, "spoon": "d" * 32}
    index = {uids[c]: f"glbs/000-00{k}/{uids[c]}.glb" for k, c in enumerate(("apple", "bowl", "knife"))}
    server.files["/hf/object-paths.json.gz"] = gzip.compress(json.dumps(index).encode())
    glb = trimesh.creation.box((0.03, 0.03, 0.03)).export(file_type="glb")
    for rel in index.values():
        server.files[f"/hf/{rel}"] = glb
    reg = tmp_path / "registry.json"
    reg.write_text(json.dumps({"objaverse": {k: [v] for k, v in uids.items()}}))
    assert sorted(c for _, c in read_registry(reg)) == ["apple", "bowl", "knife", "spoon"]
    folder = fetch_objaverse(reg, tmp_path / "cache", f"{server.url}/hf")
    fetched = {p for p, _ in server.requests}
    assert f"/hf/{index[uids['bowl']]}" not in fetched  # a receptacle: not in the paper's set
    sources, missing = scan_folder(folder)
    cats = {s.name: s.category for s in sources}
    assert cats == {f"apple_{'a' * 8}": "fruit_vegetable", f"knife_{'c' * 8}": "household_utensil_tool"}
    assert not missing  # the spoon's uid is not in the index: reported while downloading, not listed
    # the CSV form of the registry gives the same pairs
    csv = tmp_path / "registry.csv"
    csv.write_text("uid,category\n" + "".join(f"{v},{k}\n" for k, v in uids.items()))
    assert sorted(read_registry(csv)) == sorted(read_registry(reg))


def test_registry_errors(tmp_path):
    from grit_cli.assets.download import read_registry
    from grit_cli.errors import GritError

    with pytest.raises(GritError, match="does not exist"):
        read_registry(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(GritError, match="category -> uids"):
        read_registry(bad)


def test_downloaded_folder_builds(server, tmp_path):
    """--source ycb end to end through the CLI, against the local server."""
    from conftest import run_grit

    server.files["/data/google/061_foam_brick_google_16k.tgz"] = _tgz(
        {"061_foam_brick/google_16k/textured.obj": _box_obj((0.05, 0.075, 0.05))}
    )
    r = run_grit(
        "assets", "--source", "ycb", "--only", "061_foam_brick", "--base-url", f"{server.url}/data",
        "--download-dir", str(tmp_path / "dl"), "--json", "--quiet",
        "--set", "remesh.resolution=32", "--set", "coacd.mcts_iterations=10", "--set", "grid.resolution=8",
        env={"GRIT_HOME": str(tmp_path)},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["objects"] == 1 and s["rows"][0]["category"] == "other" and Path(s["folder"]).name == "ycb"
