"""Planner backends: VLMs behind their client libraries (Gemini, any OpenAI-compatible server)
and the offline geometry planner. A VLM backend turns a prompt and an image into raw answer
text, or raises `BackendError` (transport, quota, auth) or `AnswerInvalid` (a refusal).

API keys come only from the environment or a key file, never from options or the command line,
and never appear in logs, errors or plans (`Redactor`).
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from grit_cli.errors import GritError

KEY_ENV = {"gemini": ("GEMINI_API_KEY", "GOOGLE_API_KEY"), "openai": ("OPENAI_API_KEY",)}
KEY_FILE_ENV = "GRIT_KEYS"  # default key file: $GRIT_KEYS, else ~/.config/grit/keys.toml
DEFAULT_MODELS = {"gemini": "gemini-3-pro-preview", "openai": "gpt-4o", "offline": "grit-offline-1"}


class BackendError(Exception):
    """A VLM call failed before an answer came back; `retryable` says whether trying again may help."""

    def __init__(self, kind: str, message: str, retryable: bool, retry_after: float | None = None):
        super().__init__(message)
        self.kind = (
            kind  # rate_limit, timeout, connection, server, auth, not_found, bad_request, bad_response
        )
        self.message = message
        self.retryable = retryable
        self.retry_after = retry_after


def status_error(code: int | None, message: str, retry_after: float | None = None) -> BackendError:
    """The BackendError of an HTTP status code."""
    if code == 429:
        return BackendError("rate_limit", f"rate limited (HTTP 429): {message}", True, retry_after)
    if code in (401, 403):
        return BackendError("auth", f"the API key was rejected (HTTP {code}): {message}", False)
    if code == 404:
        return BackendError(
            "not_found", f"not found (HTTP 404; check --model and --base-url): {message}", False
        )
    if code in (408, 409) or (code is not None and code >= 500):
        return BackendError("server", f"server error (HTTP {code}): {message}", True, retry_after)
    return BackendError("bad_request", f"request refused (HTTP {code}): {message}", False)


def retry_after_seconds(headers) -> float | None:
    """The Retry-After header of a response in seconds (delta form only), if any."""
    try:
        value = headers.get("retry-after") if headers is not None else None
        return max(0.0, float(value)) if value is not None else None
    except (TypeError, ValueError):
        return None


class Redactor:
    """Replaces every known secret in a text with '***'."""

    def __init__(self, secrets: list[str]):
        self.secrets = sorted({s for s in secrets if s and len(s) >= 4}, key=len, reverse=True)

    def __call__(self, text: str) -> str:
        for s in self.secrets:
            text = text.replace(s, "***")
        return text


def find_key(backend: str, key_file: Path | None = None) -> str | None:
    """The API key of `backend`: from `key_file` if given, else the environment, else the default key file.

    A key file is TOML with `gemini_api_key` / `openai_api_key`, or a single line holding the key."""
    if key_file is not None:
        key = _key_from_file(Path(key_file), backend, explicit=True)
        if key:
            return key
    for var in KEY_ENV.get(backend, ()):
        if os.environ.get(var, "").strip():
            return os.environ[var].strip()
    default = Path(os.environ.get(KEY_FILE_ENV) or Path.home() / ".config" / "grit" / "keys.toml")
    return _key_from_file(default, backend, explicit=False) if default.is_file() else None


def _key_from_file(path: Path, backend: str, explicit: bool) -> str | None:
    if not path.is_file():
        if explicit:
            raise GritError(f"API key file {path} does not exist: check --api-key-file")
        return None
    text = path.read_text().strip()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        data = None
    if data:
        key = data.get(f"{backend}_api_key")
        return str(key).strip() if key else None
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if len(lines) == 1 and " " not in lines[0] and "=" not in lines[0]:
        return lines[0]
    if explicit:
        raise GritError(
            f"API key file {path} is neither TOML with {backend}_api_key nor a single-line key: fix the file"
        )
    return None
