"""Any OpenAI-compatible chat-completions endpoint (OpenAI, vLLM, Ollama, LM Studio...) through
the openai client, with a strict JSON-schema response format."""

from __future__ import annotations

import base64

from grit_cli.plan.backends import BackendError, retry_after_seconds, status_error
from grit_cli.plan.schema import AnswerInvalid

LOCAL_KEY = "EMPTY"  # what local servers (vLLM, Ollama) accept when no key is configured


class OpenAICompatBackend:
    """chat.completions with the prompt, the image as a data URL and response_format json_schema."""

    name = "openai"

    def __init__(
        self,
        api_key: str | None,
        model: str,
        base_url: str | None = None,
        timeout_s: float = 60.0,
        temperature: float | None = None,
    ):
        from openai import OpenAI

        self.model = model
        self.temperature = temperature
        # One attempt per call: the planner owns retries and backoff.
        self._client = OpenAI(
            api_key=api_key or LOCAL_KEY, base_url=base_url, max_retries=0, timeout=timeout_s
        )
        self._json_schema = True  # falls back to json_object once if the server rejects json_schema

    def ask(self, system: str, prompt: str, image_png: bytes | None, schema: dict) -> str:
        """Raw answer text; raises BackendError or AnswerInvalid (a refusal or an empty answer)."""
        import openai

        content: list[dict] = [{"type": "text", "text": prompt}]
        if image_png is not None:
            url = "data:image/png;base64," + base64.b64encode(image_png).decode()
            content.append({"type": "image_url", "image_url": {"url": url}})
        messages = [{"role": "system", "content": system}, {"role": "user", "content": content}]
        kwargs = {} if self.temperature is None else {"temperature": self.temperature}
        try:
            try:
                r = self._client.chat.completions.create(
                    model=self.model, messages=messages, response_format=self._format(schema), **kwargs
                )
            except openai.BadRequestError as e:
                if not (self._json_schema and "response_format" in str(e)):
                    raise
                self._json_schema = False  # an older server without json_schema support
                r = self._client.chat.completions.create(
                    model=self.model, messages=messages, response_format=self._format(schema), **kwargs
                )
        except openai.APITimeoutError:
            raise BackendError("timeout", "the request timed out", True) from None
        except openai.APIConnectionError as e:
            raise BackendError(
                "connection", f"could not reach the server ({e.__class__.__name__})", True
            ) from None
        except openai.APIStatusError as e:
            msg = _message(e)
            raise status_error(e.status_code, msg, retry_after_seconds(e.response.headers)) from None
        except (openai.APIResponseValidationError, ValueError) as e:
            raise BackendError(
                "bad_response", f"the server's reply is not a chat completion ({e})", True
            ) from None
        if not isinstance(getattr(r, "choices", None), list):
            raise BackendError("bad_response", "the server's reply is not a chat completion", True)
        if not r.choices:
            raise AnswerInvalid("empty", "the response has no choices")
        choice = r.choices[0]
        msg = choice.message
        if getattr(msg, "refusal", None):
            raise AnswerInvalid("refusal", f"the model refused: {msg.refusal[:200]}")
        if choice.finish_reason == "content_filter":
            raise AnswerInvalid("refusal", "the answer was withheld by a content filter")
        if not msg.content:
            raise AnswerInvalid("empty", f"the answer has no content (finish reason {choice.finish_reason})")
        return msg.content

    def _format(self, schema: dict) -> dict:
        if self._json_schema:
            return {
                "type": "json_schema",
                "json_schema": {"name": "grasp_choice", "schema": schema, "strict": True},
            }
        return {"type": "json_object"}


def _message(e) -> str:
    body = getattr(e, "body", None)
    if isinstance(body, dict):
        err = body.get("error", body)
        if isinstance(err, dict) and err.get("message"):
            return str(err["message"])[:300]
    return str(getattr(e, "message", e))[:300]
