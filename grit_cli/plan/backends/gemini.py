"""Gemini through google-genai (the paper's choice): structured JSON output with a schema."""

from __future__ import annotations

from grit_cli.plan.backends import BackendError, retry_after_seconds, status_error
from grit_cli.plan.schema import AnswerInvalid

# Finish reasons that mean the model declined or was stopped by a filter, not that it answered.
_REFUSALS = {"SAFETY", "RECITATION", "BLOCKLIST", "PROHIBITED_CONTENT", "SPII", "IMAGE_SAFETY", "LANGUAGE"}


class GeminiBackend:
    """generate_content with the annotated image, the prompt and a response JSON schema."""

    name = "gemini"

    def __init__(
        self,
        api_key: str,
        model: str,
        base_url: str | None = None,
        timeout_s: float = 60.0,
        temperature: float | None = None,
    ):
        from google import genai
        from google.genai import types

        self.model = model
        self.temperature = temperature
        self._types = types
        # Retries are the planner's (bounded, logged, with a fallback), so the client makes one attempt.
        http = types.HttpOptions(
            base_url=base_url,
            timeout=max(1, int(timeout_s * 1000)),
            retry_options=types.HttpRetryOptions(attempts=1),
        )
        self._client = genai.Client(api_key=api_key, http_options=http)

    def ask(self, system: str, prompt: str, image_png: bytes | None, schema: dict) -> str:
        """Raw answer text; raises BackendError or AnswerInvalid (a refusal or an empty answer)."""
        from google.genai import errors

        types = self._types
        contents: list = [prompt]
        if image_png is not None:
            contents = [types.Part.from_bytes(data=image_png, mime_type="image/png"), prompt]
        config = types.GenerateContentConfig(
            system_instruction=system,
            response_mime_type="application/json",
            response_json_schema=schema,
            temperature=self.temperature,
        )
        try:
            r = self._client.models.generate_content(model=self.model, contents=contents, config=config)
        except errors.APIError as e:
            headers = getattr(getattr(e, "response", None), "headers", None)
            raise status_error(
                e.code, str(e.message or e.status or ""), retry_after_seconds(headers)
            ) from None
        except ValueError as e:  # a 200 whose body is not JSON (a proxy's error page)
            raise BackendError(
                "bad_response", f"the server's reply is not a Gemini response ({e})", True
            ) from None
        except Exception as e:  # transport errors come from httpx or its fork httpx2
            err = _transport_error(e)
            if err is None:
                raise
            raise err from None
        feedback = getattr(r, "prompt_feedback", None)
        if feedback is not None and getattr(feedback, "block_reason", None):
            raise AnswerInvalid("refusal", f"the prompt was blocked ({_name(feedback.block_reason)})")
        if not r.candidates:
            raise AnswerInvalid("empty", "the response has no candidates")
        reason = _name(r.candidates[0].finish_reason)
        if reason in _REFUSALS:
            raise AnswerInvalid("refusal", f"the model declined (finish reason {reason})")
        text = r.text
        if not text:
            raise AnswerInvalid("empty", f"the response has no text (finish reason {reason or 'none'})")
        return text


def _name(v) -> str:
    return str(getattr(v, "name", v) or "")


def _transport_error(e: Exception) -> BackendError | None:
    kind = type(e).__name__
    if "Timeout" in kind:
        return BackendError("timeout", f"the request timed out ({kind})", True)
    if any(s in kind for s in ("Connect", "Network", "RemoteProtocol", "ReadError", "Transport")):
        return BackendError("connection", f"could not reach the server ({kind}: {e})", True)
    return None
