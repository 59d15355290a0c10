"""Validation of a planner's answer: the JSON it returns must name a type of the allowed set and
one of the drawn candidates. Every failure is an `AnswerInvalid` with a short reason."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Sequence

from grit_cli.errors import GritError
from grit_cli.taxonomy.feix import BY_SLUG, FeixType, lookup


class AnswerInvalid(Exception):
    """The backend answered, but not with a usable choice (bad JSON, unknown type, refusal...)."""

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind = kind  # "malformed", "unknown_taxonomy", "bad_candidate", "refusal", "empty"
        self.reason = reason


@dataclasses.dataclass(frozen=True)
class Answer:
    """A validated choice: a grasp type, a candidate index, the reason and the raw text."""

    taxonomy: FeixType
    candidate: int
    rationale: str
    raw: str


_FENCE = re.compile(r"^```(?:json)?\s*(.*?)\s*```$", re.DOTALL)


def _no_constant(name: str):
    raise ValueError(f"the answer holds {name}, which is not a number JSON allows")


def parse_answer(raw: str | None, allowed: Sequence[FeixType], n_candidates: int) -> Answer:
    """Validate a raw answer text against the allowed types and the number of candidates."""
    if raw is None or not raw.strip():
        raise AnswerInvalid("empty", "the answer is empty")
    text = raw.strip()
    m = _FENCE.match(text)  # some servers wrap JSON in a Markdown fence despite the schema
    if m:
        text = m.group(1)
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as e:
        snippet = text[:80].replace("\n", " ")
        raise AnswerInvalid(
            "malformed", f"the answer is not JSON ({e.msg} at {e.pos}): {snippet!r}"
        ) from None
    except ValueError as e:
        raise AnswerInvalid("malformed", str(e)) from None
    if not isinstance(data, dict):
        raise AnswerInvalid("malformed", f"the answer is JSON {type(data).__name__}, not an object")
    missing = [k for k in ("taxonomy_id", "candidate") if k not in data]
    if missing:
        raise AnswerInvalid("malformed", f"the answer lacks {', '.join(missing)}")
    taxonomy = _taxonomy(data["taxonomy_id"], allowed)
    cand = data["candidate"]
    if isinstance(cand, str) and cand.strip().isdigit():
        cand = int(cand.strip())
    bad = isinstance(cand, bool) or not isinstance(cand, int | float) or not math.isfinite(cand)
    if bad or cand != int(cand):
        raise AnswerInvalid("bad_candidate", f"candidate {cand!r} is not an integer index")
    cand = int(cand)
    if not 0 <= cand < n_candidates:
        raise AnswerInvalid("bad_candidate", f"candidate {cand} is not one of 0..{n_candidates - 1}")
    rationale = data.get("rationale", "")
    if not isinstance(rationale, str):
        rationale = json.dumps(rationale)
    return Answer(taxonomy, cand, rationale.strip(), raw)


def _taxonomy(value, allowed: Sequence[FeixType]) -> FeixType:
    allowed_ids = {t.id for t in allowed}
    t = None
    if isinstance(value, bool):
        pass
    elif isinstance(value, int) or (
        isinstance(value, float) and math.isfinite(value) and value == int(value)
    ):
        t = next((a for a in allowed if a.id == int(value)), None)
    elif isinstance(value, str):
        v = value.strip()
        try:  # an id as a string, or a name
            t = lookup(v)
        except GritError:
            t = BY_SLUG.get(v.lower().replace(" ", "_").replace("-", "_"))
    if t is None or t.id not in allowed_ids:
        ids = ", ".join(str(i) for i in sorted(allowed_ids))
        raise AnswerInvalid("unknown_taxonomy", f"taxonomy {value!r} is not in the allowed set ({ids})")
    return t
