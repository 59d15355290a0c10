"""grit plan's VLM backends against a local server speaking each API's wire format, through the
real client libraries (google-genai, openai): good and bad answers, 429, timeouts, keys."""

from __future__ import annotations

import base64
import io
import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest
from conftest import run_grit
from PIL import Image, ImageDraw

from grit_cli.errors import GritError, WorkFailed
from grit_cli.plan import PlanOptions, load_plans, run_plan
from grit_cli.plan.backends import BackendError
from grit_cli.plan.planner import ask_with_retries
from grit_cli.plan.schema import parse_answer
from grit_cli.taxonomy.feix import GRIT_TYPES

SECRET = "sk-test-5ecret-DO-NOT-LEAK-1234567890"
KEY_VARS = ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY")


class FakeVLM:
    """A threaded HTTP server on 127.0.0.1 that answers with scripted responses, in order (the last
    one repeats), in the wire format of Gemini (generateContent) or OpenAI (chat/completions)."""

    def __init__(self):
        self.script: list[dict] = []
        self.requests: list[dict] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):
                body = self.rfile.read(int(self.headers.get("content-length", 0)))
                fake.requests.append(
                    {"path": self.path, "headers": dict(self.headers), "json": json.loads(body)}
                )
                r = fake.script[min(len(fake.requests), len(fake.script)) - 1]
                if r.get("delay"):
                    threading.Event().wait(r["delay"])
                data = r["raw"] if "raw" in r else json.dumps(r["body"]).encode()
                try:
                    self.send_response(r.get("status", 200))
                    self.send_header("content-type", "application/json")
                    for k, v in r.get("headers", {}).items():
                        self.send_header(k, v)
                    self.send_header("content-length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except OSError:  # the client gave up (timeout tests)
                    pass

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.handle_error = lambda *a: None
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(
            target=self.server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        ).start()

    def close(self):
        self.server.shutdown()
        self.server.server_close()


def answer(backend: str, text: str | None, **extra) -> dict:
    """A 200 response carrying `text` as the model's answer."""
    if backend == "gemini":
        cand = {"content": {"role": "model", "parts": [{"text": text}]}, "finishReason": "STOP", **extra}
        return {"body": {"candidates": [cand], "modelVersion": "fake-gemini"}}
    msg = {"role": "assistant", "content": text, **extra}
    choice = {"index": 0, "message": msg, "finish_reason": "stop"}
    return {
        "body": {"id": "c1", "object": "chat.completion", "created": 0, "model": "fake", "choices": [choice]}
    }


def refusal(backend: str) -> dict:
    if backend == "gemini":
        return {
            "body": {"candidates": [{"content": {"role": "model", "parts": []}, "finishReason": "SAFETY"}]}
        }
    return answer("openai", None, refusal="I can't help with that request.")


def error(backend: str, status: int, message: str, headers: dict | None = None) -> dict:
    if backend == "gemini":
        body = {"error": {"code": status, "message": message, "status": "RESOURCE_EXHAUSTED"}}
    else:
        body = {"error": {"message": message, "type": "requests", "code": "rate_limit_exceeded"}}
    return {"status": status, "body": body, "headers": headers or {}}


def good(taxonomy_id=14, candidate=3, rationale="a small round object: fingertips"):
    return json.dumps({"taxonomy_id": taxonomy_id, "candidate": candidate, "rationale": rationale})


@pytest.fixture
def vlm():
    s = FakeVLM()
    yield s
    s.close()


@pytest.fixture
def keys(monkeypatch, tmp_path):
    """No key from the developer's environment or key file; tests set the ones they need."""
    for k in KEY_VARS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("GRIT_KEYS", str(tmp_path / "no-keys.toml"))
    return monkeypatch


@pytest.fixture
def scene_png(tmp_path) -> Path:
    img = Image.new("RGB", (320, 240), (90, 90, 100))
    ImageDraw.Draw(img).ellipse([140, 100, 180, 140], fill=(200, 40, 40))
    p = tmp_path / "scene.png"
    img.save(p)
    return p


def _opts(backend, vlm, image, tmp_path, **kw) -> PlanOptions:
    return PlanOptions(
        images=(image,),
        task="pick up the strawberry gently",
        backend=backend,
        base_url=vlm.url + ("/v1" if backend == "openai" else ""),
        attempts=kw.pop("attempts", 2),
        backoff_s=0.01,
        timeout_s=kw.pop("timeout_s", 5.0),
        out=tmp_path / "out",
        **kw,
    )


def _key_env(backend, keys):
    keys.setenv("GEMINI_API_KEY" if backend == "gemini" else "OPENAI_API_KEY", SECRET)


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_good_answer_becomes_the_plan(backend, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    vlm.script = [answer(backend, good(14, 3))]
    res = run_plan(_opts(backend, vlm, scene_png, tmp_path))
    plan = load_plans(res.out)["scene"]
    assert plan["taxonomy"] == {"id": 14, "name": "Tripod", "slug": "tripod"}
    assert plan["candidate"] == 3 and plan["backend"] == backend and plan["attempts"] == 1
    assert plan["raw"] == good(14, 3) and plan["rationale"].startswith("a small round")
    cand = plan["candidates"][3]
    assert plan["wrist_quat_wxyz"] == cand["wrist_quat_wxyz"] and plan["approach"] == cand["approach"]
    assert (res.out / "scene.annotated.png").exists()

    (req,) = vlm.requests
    body, headers = req["json"], req["headers"]
    if backend == "gemini":
        assert req["path"].endswith("models/gemini-3-pro-preview:generateContent")
        assert headers["x-goog-api-key"] == SECRET
        parts = body["contents"][0]["parts"]
        png = base64.urlsafe_b64decode(parts[0]["inlineData"]["data"])  # pydantic's bytes encoding
        prompt = parts[1]["text"]
        cfg = body["generationConfig"]
        assert cfg["responseMimeType"] == "application/json"
        schema = cfg["responseJsonSchema"]
    else:
        assert req["path"] == "/v1/chat/completions" and body["model"] == "gpt-4o"
        assert headers["authorization"] == f"Bearer {SECRET}"
        content = body["messages"][1]["content"]
        prompt = content[0]["text"]
        png = base64.b64decode(content[1]["image_url"]["url"].split(",", 1)[1])
        fmt = body["response_format"]
        assert fmt["type"] == "json_schema" and fmt["json_schema"]["strict"] is True
        schema = fmt["json_schema"]["schema"]
    assert set(schema["required"]) == {"taxonomy_id", "candidate", "rationale"}
    sent = Image.open(io.BytesIO(png))
    assert sent.size == (320, 240)
    assert not np.array_equal(np.asarray(sent.convert("RGB")), np.asarray(Image.open(scene_png)))  # annotated
    assert "pick up the strawberry gently" in prompt
    for t in GRIT_TYPES:
        assert f"  {t.id}: {t.name} [" in prompt
    assert sum(line.startswith("  ") and ": approach" in line for line in prompt.splitlines()) == 10


BAD_ANSWERS = {
    "not_json": ("Sure! For a strawberry I would use a tripod grasp.", "not JSON"),
    "no_keys": (json.dumps({"grasp": "tripod"}), "lacks taxonomy_id"),
    "excluded_type": (good(20, 0), "not in the allowed set"),  # Writing Tripod: not one of GRIT's 30
    "unknown_type": (good(99, 0), "not in the allowed set"),
    "bad_candidate": (good(14, 57), "not one of 0..9"),
    "nan_candidate": ('{"taxonomy_id": 14, "candidate": NaN, "rationale": ""}', "holds NaN"),
    "infinite_type": ('{"taxonomy_id": Infinity, "candidate": 0, "rationale": ""}', "holds Infinity"),
    "overflowing_candidate": (
        '{"taxonomy_id": 14, "candidate": 1e400, "rationale": ""}',
        "not an integer index",
    ),
    "overflowing_type": ('{"taxonomy_id": 1e400, "candidate": 0, "rationale": ""}', "not in the allowed set"),
}


@pytest.mark.parametrize("backend", ["gemini", "openai"])
@pytest.mark.parametrize("case", sorted(BAD_ANSWERS))
def test_bad_answers_are_retried_then_fail_clearly(backend, case, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    text, reason = BAD_ANSWERS[case]
    vlm.script = [answer(backend, text)]
    with pytest.raises(WorkFailed) as e:
        run_plan(_opts(backend, vlm, scene_png, tmp_path))
    assert len(vlm.requests) == 2  # bounded: `attempts` calls, no more
    assert reason in e.value.message and "after 2 attempts" in e.value.message
    assert not (tmp_path / "out").exists()  # nothing half-written


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_refusal_then_good_answer(backend, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    vlm.script = [refusal(backend), answer(backend, good(11, 0))]
    plan = load_plans(run_plan(_opts(backend, vlm, scene_png, tmp_path)).out)["scene"]
    assert plan["taxonomy"]["id"] == 11 and plan["attempts"] == 2 and len(vlm.requests) == 2


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_rate_limit_is_retried(backend, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    vlm.script = [error(backend, 429, "quota exceeded", {"Retry-After": "0"}), answer(backend, good(2, 1))]
    plan = load_plans(run_plan(_opts(backend, vlm, scene_png, tmp_path)).out)["scene"]
    assert plan["taxonomy"]["id"] == 2 and plan["attempts"] == 2


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_rate_limit_exhausted_falls_back_offline_when_asked(backend, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    vlm.script = [error(backend, 429, "quota exceeded")]
    with pytest.raises(WorkFailed, match="429"):
        run_plan(_opts(backend, vlm, scene_png, tmp_path))
    res = run_plan(_opts(backend, vlm, scene_png, tmp_path, fallback="offline"))
    plan = load_plans(res.out)["scene"]
    assert plan["backend"] == "offline" and plan["fallback"]["from"] == backend
    assert "429" in plan["fallback"]["reason"] and len(plan["fallback"]["failures"]) == 2


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_timeout_is_retried_then_fails(backend, vlm, keys, scene_png, tmp_path):
    _key_env(backend, keys)
    vlm.script = [{**answer(backend, good()), "delay": 1.5}]
    with pytest.raises(WorkFailed, match="timed out"):
        run_plan(_opts(backend, vlm, scene_png, tmp_path, timeout_s=0.3))
    assert len(vlm.requests) == 2


@pytest.mark.parametrize("backend", ["gemini", "openai"])
@pytest.mark.parametrize("status, says", [(401, "API key was rejected"), (404, "check --model")])
def test_rejected_key_or_model_is_a_usage_error_without_retries(
    backend, status, says, vlm, keys, scene_png, tmp_path
):
    _key_env(backend, keys)
    vlm.script = [error(backend, status, "API key not valid" if status == 401 else "model not found")]
    with pytest.raises(GritError) as e:
        run_plan(_opts(backend, vlm, scene_png, tmp_path, attempts=3))
    assert e.value.exit_code == 2 and says in e.value.message
    assert len(vlm.requests) == 1


class _Flaky:
    name, model = "fake", "fake-1"

    def __init__(self, failures):
        self.failures = list(failures)

    def ask(self, system, prompt, image, schema):
        if self.failures:
            f = self.failures.pop(0)
            if isinstance(f, Exception):
                raise f
            return f
        return good(1, 0)


def test_backoff_doubles_and_retry_after_wins():
    sleeps: list[float] = []
    opts = PlanOptions(attempts=4, backoff_s=0.5, max_backoff_s=30.0)
    flaky = _Flaky(["oops", BackendError("rate_limit", "429", True, retry_after=7.0), "{}"])
    ans, attempt = ask_with_retries(flaky, "p", None, list(GRIT_TYPES), 10, opts, str, sleep=sleeps.append)
    assert attempt == 4 and ans.taxonomy.id == 1
    assert sleeps == [0.5, 7.0, 2.0]  # 0.5 * 2^k, except where the server said when to come back
    capped = PlanOptions(attempts=2, backoff_s=100.0, max_backoff_s=3.0)
    ask_with_retries(_Flaky(["x"]), "p", None, list(GRIT_TYPES), 10, capped, str, sleep=sleeps.append)
    assert sleeps[-1] == 3.0


def test_answer_validation_accepts_names_and_fenced_json():
    types = list(GRIT_TYPES)
    a = parse_answer(
        '```json\n{"taxonomy_id": "Power Sphere", "candidate": "2", "rationale": "x"}\n```', types, 3
    )
    assert a.taxonomy.id == 11 and a.candidate == 2
    restricted = [t for t in types if t.id in (1, 2)]
    with pytest.raises(Exception, match="not in the allowed set"):
        parse_answer(good(11, 0), restricted, 3)


def test_auto_picks_a_backend_from_the_configured_keys(vlm, keys, scene_png, tmp_path):
    opts = _opts("auto", vlm, scene_png, tmp_path)
    no_url = PlanOptions(**{**opts.__dict__, "base_url": None, "out": tmp_path / "o1"})
    assert load_plans(run_plan(no_url).out)["scene"]["backend"] == "offline"  # no key anywhere
    vlm.script = [answer("openai", good(3, 2))]
    with_url = PlanOptions(**{**opts.__dict__, "base_url": vlm.url + "/v1", "out": tmp_path / "o2"})
    plan = load_plans(run_plan(with_url).out)["scene"]  # a local server needs no key
    assert plan["backend"] == "openai" and plan["taxonomy"]["id"] == 3
    assert vlm.requests[-1]["headers"]["authorization"] == "Bearer EMPTY"


def test_key_file_is_read(vlm, keys, scene_png, tmp_path):
    kf = tmp_path / "keys.toml"
    kf.write_text(f'openai_api_key = "{SECRET}"\n')
    vlm.script = [answer("openai", good(3, 2))]
    run_plan(_opts("openai", vlm, scene_png, tmp_path, api_key_file=kf))
    assert vlm.requests[-1]["headers"]["authorization"] == f"Bearer {SECRET}"
    with pytest.raises(GritError, match="needs a key"):
        run_plan(PlanOptions(images=(scene_png,), backend="gemini", out=tmp_path / "o3"))


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_cli_never_prints_or_stores_the_key(backend, vlm, scene_png, tmp_path):
    # A misbehaving server that echoes the key back, in an error and in the answer.
    vlm.script = [
        error(backend, 429, f"quota exceeded for key {SECRET}"),
        answer(backend, good(14, 1, rationale=f"chosen for {SECRET}")),
    ]
    env = {k: "" for k in KEY_VARS}
    env.update(
        {
            "GRIT_KEYS": str(tmp_path / "none"),
            ("GEMINI_API_KEY" if backend == "gemini" else "OPENAI_API_KEY"): SECRET,
        }
    )
    out = tmp_path / "cli"
    url = vlm.url + ("/v1" if backend == "openai" else "")
    args = [
        "plan",
        "--image",
        str(scene_png),
        "--task",
        "pick it up",
        "--backend",
        backend,
        "--base-url",
        url,
    ]
    r = run_grit(*args, "--out", str(out), "--set", "backoff_s=0.01", "--json", cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    assert SECRET not in r.stdout and SECRET not in r.stderr
    assert "429" in r.stderr  # the retry is logged, with the key masked
    for f in out.rglob("*"):
        if f.is_file():
            assert SECRET.encode() not in f.read_bytes(), f
    plan = json.loads((out / "plan.json").read_text())
    assert (
        plan["rationale"] == "chosen for ***" and json.loads(r.stdout)["plans"]["scene"]["taxonomy_id"] == 14
    )


def test_cli_failure_is_one_sentence_and_exit_1(vlm, scene_png, tmp_path):
    vlm.script = [answer("openai", "I think a tripod grasp.")]
    out = tmp_path / "cli"
    env = {"OPENAI_API_KEY": SECRET, "GRIT_KEYS": str(tmp_path / "none")}
    r = run_grit(
        "plan", "--image", str(scene_png), "--backend", "openai", "--base-url", vlm.url + "/v1",
        "--attempts", "2", "--set", "backoff_s=0.01", "--out", str(out), cwd=tmp_path, env=env,
    )  # fmt: skip
    assert r.returncode == 1
    assert "Traceback" not in r.stderr and "--fallback offline" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("backend", ["gemini", "openai"])
def test_a_reply_that_is_not_json_is_retried_and_can_fall_back(backend, vlm, keys, scene_png, tmp_path):
    """A 200 whose body is not the API's JSON (a proxy's error page) is a retryable failure, never a crash."""
    _key_env(backend, keys)
    page = {"raw": b"<html><body>502 Bad Gateway</body></html>"}
    vlm.script = [page, answer(backend, good(11, 0))]
    plan = load_plans(run_plan(_opts(backend, vlm, scene_png, tmp_path)).out)["scene"]
    assert plan["taxonomy"]["id"] == 11 and plan["attempts"] == 2
    vlm.script, vlm.requests = [page], []
    with pytest.raises(WorkFailed, match="after 2 attempts .last: the server.s reply is not a"):
        run_plan(_opts(backend, vlm, scene_png, tmp_path / "b"))
    assert len(vlm.requests) == 2 and not (tmp_path / "b" / "out").exists()
    plan = load_plans(run_plan(_opts(backend, vlm, scene_png, tmp_path / "c", fallback="offline")).out)[
        "scene"
    ]
    assert plan["backend"] == "offline" and plan["fallback"]["from"] == backend
