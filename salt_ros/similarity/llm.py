"""LLM fuzzy matching: a language model ranks the candidate goals for a person's intent.

The SALT paper (Jeong, Chen, Bajcsy) asks GPT-4o "The user intends to <intent>. Given <goal>,
which item is the closest related to it?". Here the question is extended to a full ranking of
the listed candidates, answered as a JSON array of their ids, and a candidate's distance is
1 + its position in that ranking (the requested goal itself is at distance 0).

The GPT-4o results of the paper cannot be reproduced offline: they depend on a hosted model
that this package neither ships nor can reach without a network. The measure runs against any
OpenAI-compatible chat-completions server, hosted or local (for example llama.cpp's
``llama-server``, vLLM or Ollama), configured by URL (``similarity.llm.url`` or the
``SALT_LLM_URL`` environment variable), model name and the name of the environment variable that
holds the API key. Rankings, and therefore results, depend on the model that answers.

Every network problem (refused connection, timeout, HTTP error, an answer that names none of
the candidates) ends in :class:`SimilarityUnavailableError`, after retries where a retry can
help; a bad configuration is a :class:`SimilarityConfigError` when the measure is built. The
constructor never contacts the server.
"""

from __future__ import annotations

import http.client
import json
import math
import os
import re
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from collections import OrderedDict
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import torch

from salt_ros.similarity.base import (
    SimilarityConfigError,
    SimilarityMeasure,
    SimilarityUnavailableError,
)
from salt_ros.similarity.catalog import ObjectCatalog, normalise_intent

#: Environment variable read when no URL is given.
URL_ENV = "SALT_LLM_URL"

SYSTEM_PROMPT = (
    "You rank household objects by how closely they are related to a goal object, given what "
    "the user intends to do. Answer with the JSON array of item ids only, with no other text."
)

# A chat answer ranking ten items is a few hundred bytes; refuse anything absurd.
MAX_RESPONSE_BYTES = 1 << 20
# Answers kept in memory (least recently used dropped first).
CACHE_SIZE = 1024
# How much of an HTTP error body an error message quotes.
_EXCERPT = 200
# Leading list markers an answer may put before an item: "1. ", "2) ", "#3 ", "- ", "* ".
_NUMBERING = re.compile(r"^\s*(?:#?\d+\s*[.):\-]\s*|#\d+\s+|[-*\u2022]\s+)")
_QUOTES = "\"'`\u201c\u201d\u2018\u2019"
_ARTICLE = re.compile(r"^(?:a|an|the)_")


class _RetryableError(Exception):
    """One attempt gave nothing usable; a retry may help."""


def _key(text: str) -> str:
    """Case, quotes, list numbering and space / underscore / hyphen do not change an item."""
    s = str(text).strip().strip(_QUOTES).strip()
    s = _NUMBERING.sub("", s)
    s = s.strip().strip(_QUOTES).strip().rstrip(".,;:!").strip().strip(_QUOTES)
    return re.sub(r"[\s_\-]+", "_", s.lower()).strip("_")


def _forms(candidate: str, description: str | None) -> set[str]:
    """Normalised spellings under which an answer may name a candidate."""
    forms = {_key(candidate)}
    if description:
        d = _key(description)
        forms |= {d, _ARTICLE.sub("", d)}
    return {f for f in forms if f}


def _form_pattern(form: str) -> re.Pattern[str]:
    """A form found in free text: separators as any run of space, underscore or hyphen."""
    body = r"[\s_\-]+".join(re.escape(t) for t in form.split("_"))
    return re.compile(rf"(?<![a-z0-9]){body}(?![a-z0-9])")


def _scan(text: str, forms: Mapping[str, set[str]]) -> list[str]:
    """Candidates named in free text, in order of first appearance (longest match wins)."""
    low = text.lower()
    hits = []  # (start, end, candidate)
    for cand, fs in forms.items():
        for f in fs:
            hits += [(m.start(), m.end(), cand) for m in _form_pattern(f).finditer(low)]
    taken: list[tuple[int, int]] = []
    kept = []
    for start, end, cand in sorted(hits, key=lambda h: (h[0] - h[1], h[0])):
        if all(end <= a or start >= b for a, b in taken):
            taken.append((start, end))
            kept.append((start, cand))
    order: list[str] = []
    for _, cand in sorted(kept):
        if cand not in order:
            order.append(cand)
    return order


def _json_arrays(text: str) -> Iterator[list[Any]]:
    """The JSON arrays that decode at each ``[`` of the text, in order (outer before inner)."""
    decoder = json.JSONDecoder()
    pos = text.find("[")
    while pos >= 0:
        try:
            value, _ = decoder.raw_decode(text, pos)
        except ValueError:
            value = None
        if isinstance(value, list):
            yield value
        pos = text.find("[", pos + 1)


def _element_text(element: Any) -> str | None:
    """The item an array element names: a string, or an object's id / name field."""
    if isinstance(element, str):
        return element
    if isinstance(element, Mapping):
        for field in ("id", "item", "name", "object"):
            if isinstance(element.get(field), str):
                return element[field]
    return None


def _match(item: str, lookup: Mapping[str, str], forms: Mapping[str, set[str]]) -> str | None:
    """The candidate an array element names, or None."""
    k = _key(item)
    if k in lookup:
        return lookup[k]
    head, sep, _ = item.partition(":")  # "red_mug: a glossy red ceramic coffee mug"
    if sep and _key(head) in lookup:
        return lookup[_key(head)]
    found = _scan(item, forms)
    return found[0] if len(found) == 1 else None


def parse_ranking(
    text: str, candidates: Sequence[str], descriptions: Mapping[str, str] | None = None
) -> tuple[list[str], list[str]]:
    """Read a ranking of ``candidates`` from an LLM answer.

    A JSON array anywhere in the text (fenced or not) is preferred: the first one that names a
    candidate. Its elements may be ids or descriptions (``descriptions`` maps id to text), in
    any case, with spaces, underscores or hyphens, quoted or numbered. Without such an array
    the text is scanned for ids and descriptions, in order of first appearance.

    Returns the ranked candidates (each at most once, in the answer's order) and notes on what
    was dropped, repeated, left out or read by fallback. Candidates the answer leaves out are
    not in the ranking (the caller ties them last); an empty ranking means the answer named
    none of them.
    """
    candidates = list(dict.fromkeys(candidates))
    descriptions = descriptions or {}
    forms = {c: _forms(c, descriptions.get(c)) for c in candidates}
    lookup = {f: c for c in candidates for f in forms[c]}
    notes: list[str] = []
    ranking: list[str] = []

    for array in _json_arrays(text):
        matched = []
        unknown = []
        for element in array:
            item = _element_text(element)
            cand = _match(item, lookup, forms) if item is not None else None
            if cand is None:
                unknown.append(element)
            else:
                matched.append((element, cand))
        if not matched:
            continue
        for element, cand in matched:
            if cand in ranking:
                named = cand if element == cand else f"{element!r} ({cand})"
                notes.append(f"duplicate {named} kept at its first position")
            else:
                ranking.append(cand)
        if unknown:
            shown = ", ".join(repr(u) for u in unknown)
            notes.append(f"dropped items that are not candidates: {shown}")
        break
    else:
        ranking = _scan(text, forms)
        if ranking:
            notes.append("no JSON array of candidates; ranked by first mention in the text")

    if not ranking:
        return [], [*notes, "the answer names none of the candidates"]
    missing = [c for c in candidates if c not in ranking]
    if missing:
        notes.append(f"not ranked by the answer, tied last: {', '.join(missing)}")
    return ranking, notes


def _content(payload: bytes) -> str:
    """choices[0].message.content of a chat-completions response; _RetryableError otherwise."""
    try:
        data = json.loads(payload.decode("utf-8"))
        content = data["choices"][0]["message"]["content"]
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        excerpt = payload[:_EXCERPT].decode("utf-8", "replace")
        raise _RetryableError(
            f"malformed chat-completions response ({exc!r}): {excerpt!r}"
        ) from exc
    if isinstance(content, list):  # content parts: [{"type": "text", "text": ...}, ...]
        content = "".join(
            p["text"] for p in content if isinstance(p, Mapping) and isinstance(p.get("text"), str)
        )
    if not isinstance(content, str) or not content.strip():
        raise _RetryableError("the response has no message content")
    return content


class LLMSimilarity(SimilarityMeasure):
    """Distances from a ranking that an OpenAI-compatible chat model gives.

    ``endpoint`` is the chat-completions URL POSTed to, ``calls`` counts the HTTP attempts made
    (retries included, cache hits not) and ``last_notes`` holds the parse notes of the last
    :meth:`distances` call. Answers are cached in memory per (model, intent, requested goal,
    other candidates).
    """

    name = "llm"
    uses_intent = True

    @property
    def notes(self) -> tuple[str, ...]:
        """The parse notes of the last call, for the filter's decision reason."""
        return tuple(n for n in self.last_notes if not n.startswith("cached answer"))

    def __init__(
        self,
        catalog: ObjectCatalog,
        url: str | None = None,
        model: str = "gpt-4o",
        api_key_env: str = "OPENAI_API_KEY",
        timeout: float = 10.0,
        retries: int = 2,
        backoff: float = 0.5,
    ):
        url = (url or "").strip() or os.environ.get(URL_ENV, "").strip()
        if not url:
            raise SimilarityConfigError(
                f"no LLM endpoint configured: set similarity.llm.url or {URL_ENV} to the base "
                "URL of an OpenAI-compatible server (for example http://127.0.0.1:8080/v1)"
            )
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise SimilarityConfigError(f"LLM endpoint {url!r} is not an http(s) URL")
        if not isinstance(model, str) or not model.strip():
            raise SimilarityConfigError("the LLM model name must be a non-empty string")
        try:
            timeout, backoff = float(timeout), float(backoff)
        except (TypeError, ValueError) as exc:
            raise SimilarityConfigError(f"LLM timeout and backoff must be numbers: {exc}") from exc
        if not (math.isfinite(timeout) and timeout > 0):
            raise SimilarityConfigError(f"LLM timeout must be > 0 s, got {timeout}")
        if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
            raise SimilarityConfigError(f"LLM retries must be an integer >= 0, got {retries!r}")
        if not (math.isfinite(backoff) and backoff >= 0):
            raise SimilarityConfigError(f"LLM backoff must be >= 0 s, got {backoff}")

        self.catalog = catalog
        base = url.rstrip("/")
        self.endpoint = base if base.endswith("/chat/completions") else base + "/chat/completions"
        self.model = model.strip()
        self.api_key_env = api_key_env
        self.timeout = timeout
        self.retries = retries
        self.backoff = backoff
        self.calls = 0
        self.last_notes: list[str] = []
        # (model, intent, requested, others) -> (ranking, notes)
        self._cache: OrderedDict[tuple, tuple[list[str], list[str]]] = OrderedDict()
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ prompt
    def messages(self, others: Sequence[str], requested: str, intent: str) -> list[dict]:
        """The chat messages that ask for a ranking of ``others`` (ids) against ``requested``."""
        goal = self.catalog.description(requested)
        items = "\n".join(f"- {c}: {self.catalog.description(c)}" for c in others)
        # The paper's question; with no intent, only its second sentence.
        lead = f"The user intends to {intent}. " if intent else ""
        user = (
            f"{lead}Given {goal}, which item is the closest related to it?\n"
            "Rank all of the following items, from the most to the least related:\n"
            f"{items}\n"
            "Answer with a JSON array of the item ids only, most related first, each item "
            'exactly once, for example ["id1", "id2", ...].'
        )
        return [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": user}]

    # ------------------------------------------------------------------ measure
    def distances(self, candidates: Sequence[str], requested: str, intent: str) -> torch.Tensor:
        """0 for ``requested``, 1 + rank for the others, tied last where the model left one out.

        InvalidInputError for an id not in the catalog; SimilarityUnavailableError when the
        endpoint gives no usable ranking after the retries.
        """
        candidates = list(candidates)
        self.catalog.check_objects([*candidates, requested])
        intent = normalise_intent(intent)
        others = sorted({c for c in candidates if c != requested})
        self.last_notes = []
        if others:
            key = (self.model, normalise_intent(intent), requested, tuple(others))
            with self._lock:
                hit = self._cache.get(key)
            if hit is None:
                ranking, notes = self._ask(others, requested, intent)
                if len(ranking) == len(others):  # an incomplete answer is asked again next time
                    with self._lock:
                        self._cache[key] = (ranking, notes)
                        while len(self._cache) > CACHE_SIZE:
                            self._cache.popitem(last=False)
                self.last_notes = list(notes)
            else:
                with self._lock:
                    self._cache.move_to_end(key)
                ranking, notes = hit
                self.last_notes = [*notes, "cached answer, no request made"]
        else:
            ranking = []
        rank = {c: k for k, c in enumerate(ranking)}
        tied = len(ranking)
        d = [0.0 if c == requested else 1.0 + rank.get(c, tied) for c in candidates]
        return torch.tensor(d, dtype=torch.float32)

    # ------------------------------------------------------------------ network
    def _ask(self, others: list[str], requested: str, intent: str) -> tuple[list[str], list[str]]:
        """A parsed ranking of ``others``, with retries; SimilarityUnavailableError otherwise."""
        body = json.dumps(
            {
                "model": self.model,
                "messages": self.messages(others, requested, intent),
                "temperature": 0,
            }
        ).encode("utf-8")
        descriptions = {c: self.catalog.description(c) for c in others}
        attempts = self.retries + 1
        last_error = "no attempt made"
        for attempt in range(attempts):
            if attempt:
                time.sleep(self.backoff * 2 ** (attempt - 1))
            try:
                text = self._post(body)
                try:
                    ranking, notes = parse_ranking(text, others, descriptions)
                except Exception as exc:  # noqa: BLE001 - any answer must not crash the caller
                    raise _RetryableError(f"cannot parse the answer ({exc!r})") from exc
                if not ranking:
                    excerpt = text.strip()[:_EXCERPT]
                    raise _RetryableError(f"the answer names none of the candidates: {excerpt!r}")
                return ranking, notes
            except _RetryableError as exc:
                last_error = str(exc)
        raise SimilarityUnavailableError(
            f"LLM endpoint {self.endpoint} gave no usable ranking after {attempts} attempt(s): "
            f"{last_error}"
        )

    def _post(self, body: bytes) -> str:
        """One HTTP attempt: the answer's text, _RetryableError (retry) or a final error."""
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        key = os.environ.get(self.api_key_env, "").strip() if self.api_key_env else ""
        if key:
            headers["Authorization"] = f"Bearer {key}"
        request = urllib.request.Request(self.endpoint, data=body, headers=headers, method="POST")
        with self._lock:
            self.calls += 1
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                payload = response.read(MAX_RESPONSE_BYTES + 1)
            if len(payload) > MAX_RESPONSE_BYTES:
                raise _RetryableError(f"response larger than {MAX_RESPONSE_BYTES} bytes")
        except urllib.error.HTTPError as exc:
            try:
                excerpt = exc.read()[:_EXCERPT].decode("utf-8", "replace").strip()
            except (OSError, http.client.HTTPException):
                excerpt = ""
            finally:
                exc.close()
            message = f"HTTP {exc.code} {exc.reason}: {excerpt!r}"
            if exc.code == 429 or exc.code >= 500:
                raise _RetryableError(message) from exc
            raise SimilarityUnavailableError(
                f"LLM endpoint {self.endpoint} refused the request: {message}"
            ) from exc
        except urllib.error.URLError as exc:
            if isinstance(exc.reason, TimeoutError):
                raise _RetryableError(f"no answer within {self.timeout:g} s") from exc
            raise _RetryableError(f"cannot reach the endpoint: {exc.reason}") from exc
        except TimeoutError as exc:
            raise _RetryableError(f"no answer within {self.timeout:g} s") from exc
        except (OSError, http.client.HTTPException, ValueError) as exc:
            raise _RetryableError(f"connection failed: {exc!r}") from exc
        return _content(payload)
