"""Decoding a payload from the wire, safely: size, nesting and number limits before anything is used.

Every receiver (the service's gaze, button and sync subscribers, the bridge's clock subscriber, the
HMI's scene and feedback subscribers) decodes with :func:`decode`, which refuses, with a short
reason:

- a payload larger than the kind's limit (``too large``) or not UTF-8 (``not UTF-8``);
- nesting deeper than the kind's limit (``too deeply nested``): the parser's own recursion guard
  stops 100,000 nested ``[`` early (counted, never raised), the decoded object is then measured;
- a JSON integer beyond +-2**53 (it cannot be a float exactly) or a float that overflows to
  infinity, and ``NaN``/``Infinity`` (``number out of range``);
- a repeated key in an object (``duplicate key``: which one counts would be up to the parser);
- anything but a JSON object at the top (``not an object``) or text that is not JSON (``not JSON``).

A refused message raises :class:`BadMessage`; receivers count it in a :class:`BadCounts` by kind and
reason and drop it. Reasons come from a fixed vocabulary (field names included), so a peer cannot
grow the counts without bound.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from coop_sim.contracts.errors import MessageError

#: Largest integer a JSON number may carry (exactly representable as a float).
MAX_INT = 2**53
#: Bytes and nesting depth allowed per kind of message.
LIMITS: dict[str, tuple[int, int]] = {
    "gaze": (4096, 2),
    "button": (4096, 2),
    "sync": (4096, 2),
    "clock": (4096, 2),
    "offset": (4096, 2),
    "feedback": (16384, 3),
    "scene": (1 << 20, 6),
}
_MAX_REASONS = 256


class BadMessage(MessageError):
    """A refused wire message; ``reason`` is short and from a fixed vocabulary (it is a count's key)."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def _int(text: str) -> int:
    if len(text.lstrip("-")) > 16 or abs(v := int(text)) > MAX_INT:
        raise BadMessage("number out of range", f"integer {text[:20]}{'...' if len(text) > 20 else ''} is beyond +-2**53")
    return v


def _float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise BadMessage("number out of range", f"{text[:20]} overflows a float")
    return v


def _constant(text: str) -> Any:
    raise BadMessage("number out of range", f"{text} is not a finite number")


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        raise BadMessage("duplicate key", "an object repeats a key")
    return out


def _walk_depth(obj: Any, limit: int) -> bool:
    """Whether an already decoded object nests deeper than ``limit`` (iterative)."""
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict | list):
            if d > limit:
                return True
            stack.extend((v, d + 1) for v in (o.values() if isinstance(o, dict) else o))
    return False


def decode(payload: bytes | bytearray | str | dict[str, Any], kind: str) -> dict[str, Any]:
    """The JSON object of a payload of ``kind`` (a key of :data:`LIMITS`), or :class:`BadMessage`."""
    max_bytes, max_depth = LIMITS[kind]
    if isinstance(payload, dict):  # in process (a replayed session): only the nesting is checked
        if _walk_depth(payload, max_depth):
            raise BadMessage("too deeply nested", f"more than {max_depth} levels")
        return payload
    raw = payload.encode("utf-8", "surrogatepass") if isinstance(payload, str) else bytes(payload)
    if len(raw) > max_bytes:
        raise BadMessage("too large", f"{len(raw)} bytes, at most {max_bytes} for {kind}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise BadMessage("not UTF-8") from None
    try:
        m = json.loads(text, parse_int=_int, parse_float=_float, parse_constant=_constant, object_pairs_hook=_object)
    except BadMessage:
        raise
    except RecursionError:
        raise BadMessage("too deeply nested", f"more than {max_depth} levels") from None
    except ValueError as exc:
        raise BadMessage("not JSON", str(exc)[:80]) from None
    if _walk_depth(m, max_depth):
        raise BadMessage("too deeply nested", f"more than {max_depth} levels")
    if not isinstance(m, dict):
        raise BadMessage("not an object", f"a JSON {type(m).__name__}")
    return m


# --------------------------------------------------------------------------- field checks


def integer(m: dict[str, Any], key: str, lo: int = 0, hi: int = MAX_INT) -> int:
    v = m.get(key)
    if isinstance(v, bool) or not isinstance(v, int):
        raise BadMessage(f"bad {key}", f"{key} must be an integer, got {type(v).__name__}")
    if not lo <= v <= hi:
        raise BadMessage(f"{key} out of range", f"{key} = {v}, expected {lo}..{hi}")
    return v


def number(m: dict[str, Any], key: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    v = m.get(key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise BadMessage(f"bad {key}", f"{key} must be a finite number, got {type(v).__name__}")
    if not lo <= v <= hi:
        raise BadMessage(f"{key} out of range", f"{key} = {v}, expected {lo:g}..{hi:g}")
    return float(v)


def boolean(m: dict[str, Any], key: str) -> bool:
    v = m.get(key)
    if not isinstance(v, bool):
        raise BadMessage(f"bad {key}", f"{key} must be true or false")
    return v


_NAME = re.compile(r"[A-Za-z0-9_.\-]{0,64}")


def name(m: dict[str, Any], key: str, default: str = "") -> str:
    """A short identifier (letters, digits, ``_ . -``, at most 64), ``default`` when absent."""
    v = m.get(key, default)
    if not isinstance(v, str) or not _NAME.fullmatch(v):
        raise BadMessage(f"bad {key}", f"{key} must be a name of at most 64 letters, digits, _ . -")
    return v


def schema(m: dict[str, Any], expected: str) -> None:
    if m.get("schema") != expected:
        raise BadMessage("wrong schema", f"expected {expected!r}")


class BadCounts:
    """Refused messages counted by ``kind: reason`` (bounded: reasons beyond 256 become ``other``)."""

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}

    def add(self, kind: str, reason: str) -> None:
        k = f"{kind}: {reason}"
        if k not in self.counts and len(self.counts) >= _MAX_REASONS:
            k = f"{kind}: other"
        self.counts[k] = self.counts.get(k, 0) + 1

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        return dict(sorted(self.counts.items()))

    def copy(self) -> BadCounts:
        out = BadCounts()
        out.counts = dict(self.counts)
        return out

    def since(self, earlier: BadCounts) -> BadCounts:
        """What was counted after ``earlier`` (a copy taken then)."""
        out = BadCounts()
        out.counts = {k: n - earlier.counts.get(k, 0) for k, n in self.counts.items() if n > earlier.counts.get(k, 0)}
        return out

    def merged(self, *others: BadCounts) -> BadCounts:
        out = BadCounts()
        for c in (self, *others):
            for k, n in c.counts.items():
                out.counts[k] = out.counts.get(k, 0) + n
        return out


class SeenSeqs:
    """Which (topic, source, seq) arrived already: duplicates are dropped, sources never shadow each
    other. Bounded: at most ``max_sources`` sources per topic, and per source the newest
    ``per_source`` sequence numbers are remembered."""

    def __init__(self, max_sources: int = 8, per_source: int = 100_000) -> None:
        self.max_sources = max_sources
        self.per_source = per_source
        self._seen: dict[tuple[str, str], set[int]] = {}

    def first(self, topic: str, source: str, seq: int) -> str:
        """ "new" (and remembered), "duplicate", or "too many sources"."""
        seen = self._seen.get((topic, source))
        if seen is None:
            if sum(1 for t, _ in self._seen if t == topic) >= self.max_sources:
                return "too many sources"
            seen = self._seen[(topic, source)] = set()
        if seq in seen:
            return "duplicate"
        seen.add(seq)
        if len(seen) > 2 * self.per_source:  # forget the oldest half
            keep = sorted(seen)[-self.per_source :]
            seen.clear()
            seen.update(keep)
        return "new"
