"""Questionnaires as data (``studies/questionnaires/*.toml``) and their scoring as the source says.

A questionnaire is a list of items. A rating item (``type = "scale"``, the default) is answered
on the questionnaire's one scale of ``points`` positions (2 to 21). An answer is stored raw: the
position chosen, 1 at the left (or lowest) anchor to ``points`` at the right. Its score is
``values[position - 1]`` (the file says which value each position has), read from the other end for
a reverse-keyed item (``reverse``, 1-based item numbers). A ``slider`` is a continuous line from 0
to 100 (a visual analogue scale): its value is its score (100 minus it when reverse-keyed). The
other types are answered but never scored: ``number`` (a number within ``min``..``max``, whole when
``integer``), ``choice`` (one of ``options``, stored as its 1-based position and its text) and
``text`` (free text of at most ``max_chars``). A subscale's score is the mean (or sum) of its items'
scores (scale and slider items only); a subscale with an unanswered item has no score (None).
:meth:`Questionnaire.check` turns an answer as a page sends it into what is stored, or refuses it
with the reason.

Every questionnaire states its direction as data: ``polarity = "positive"`` when a higher score is
the better pole (more trust, more acceptance), ``"negative"`` when it is the worse one (more
workload, more sickness: the NASA-TLX, the SSQ). ``construct`` names what it measures (default: its
name); the virtual cohort answers each construct from its own latent in the right direction
(:mod:`coop_sim.study.responses`), and the report says which way is better.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from coop_sim.contracts.errors import ScenarioError
from coop_sim.scenario.toml_table import Table

SCORE_RULES = ("mean", "sum")
ITEM_TYPES = ("scale", "slider", "number", "choice", "text")
#: The item types that have a score (a subscale names only these).
SCORED_TYPES = ("scale", "slider")
SLIDER_MAX = 100.0
#: The most characters a free-text answer may have (the console's body limit is 64 KiB).
MAX_TEXT_CHARS = 2000
POLARITIES = ("positive", "negative")
#: The most positions a scale may have: 21 is the NASA-TLX's line of 20 intervals (0-100 in steps of 5).
MAX_POINTS = 21


@dataclass(frozen=True, slots=True, kw_only=True)
class Item:
    number: int
    """1-based, the order in which the items are shown (and in the source)."""
    text: str
    left: str = ""
    """A semantic differential's left and right anchors (empty: the questionnaire's ``anchors``);
    a slider's ends."""
    right: str = ""
    kind: str = "scale"
    """One of :data:`ITEM_TYPES`."""
    options: tuple[str, ...] = ()
    """A ``choice`` item's options, in the order shown."""
    lo: float = 0.0
    """A ``number`` item's range (inclusive)."""
    hi: float = 0.0
    integer: bool = False
    """A ``number`` item takes whole numbers only."""
    max_chars: int = 0
    """A ``text`` item's longest answer."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Answer:
    """One item's answer as stored: ``position`` for a scale or a choice (1-based), ``value`` for a
    slider or a number, ``text`` for free text or the choice's option; ``score`` for scored types."""

    item: int
    kind: str
    position: int | None = None
    value: float | None = None
    text: str | None = None
    score: float | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Questionnaire:
    name: str
    title: str
    source: str
    """The published source, as a reference a reader can look up."""
    instructions: str
    points: int
    values: tuple[float, ...]
    """The score of each position, left to right, for an item that is not reverse-keyed."""
    anchors: tuple[str, ...]
    """Labels of the scale's ends (two) or of every position (``points``); empty for differentials."""
    items: tuple[Item, ...]
    reverse: frozenset[int]
    subscales: tuple[tuple[str, tuple[int, ...]], ...]
    score: str
    file: str
    weights: tuple[tuple[str, float], ...] = ()
    """A subscale's score multiplied by its weight (the SSQ's 9.54, 7.58, 13.92); none: 1."""
    composites: tuple[tuple[str, tuple[str, ...], float], ...] = ()
    """(name, subscales, weight): the weighted sum of those subscales' unweighted scores (the SSQ's
    total, 3.74 x (N + O + D) of the raw sums)."""
    polarity: str = "positive"
    """``positive``: a higher score is the better pole; ``negative``: a higher score is worse."""
    construct: str = ""
    """What the scale measures (the virtual cohort's latent); the name when the file gives none."""

    @property
    def sign(self) -> int:
        """+1 when higher is better, -1 when higher is worse."""
        return 1 if self.polarity == "positive" else -1

    def item(self, number: int) -> Item:
        if not 1 <= number <= len(self.items):
            raise ValueError(f"{self.name}: no item {number}; its items are 1..{len(self.items)}")
        return self.items[number - 1]

    def check(self, number: int, raw: object) -> Answer:
        """Item ``number``'s answer from what a page sent (a position, a number or a text as the
        item's type wants); a wrong type or a value out of range raises ValueError with the reason."""
        item = self.item(number)
        where = f"{self.name} item {number} ({item.kind})"
        if item.kind == "text":
            if not isinstance(raw, str):
                raise ValueError(f"{where}: expected a text")
            if len(raw) > item.max_chars:
                raise ValueError(f"{where}: {len(raw)} characters, at most {item.max_chars}")
            return Answer(item=number, kind="text", text=raw)
        if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
            raise ValueError(f"{where}: expected a number, got {json.dumps(raw)[:40]}")
        if item.kind in ("scale", "choice"):
            if not isinstance(raw, int):
                raise ValueError(f"{where}: expected a whole number, got {json.dumps(raw)[:40]}")
            if item.kind == "scale":
                return Answer(item=number, kind="scale", position=raw, score=self.item_score(number, raw))
            if not 1 <= raw <= len(item.options):
                raise ValueError(f"{where}: option {raw} is not in 1..{len(item.options)}")
            return Answer(item=number, kind="choice", position=raw, text=item.options[raw - 1])
        if item.kind == "slider":
            if not 0.0 <= raw <= SLIDER_MAX:
                raise ValueError(f"{where}: {raw} is not in 0..100")
            value = float(raw)
            return Answer(item=number, kind="slider", value=value, score=SLIDER_MAX - value if number in self.reverse else value)
        if item.integer and not isinstance(raw, int):
            raise ValueError(f"{where}: expected a whole number, got {json.dumps(raw)[:40]}")
        if not item.lo <= raw <= item.hi:
            raise ValueError(f"{where}: {raw} is not in {item.lo:g}..{item.hi:g}")
        return Answer(item=number, kind="number", value=float(raw))

    def item_score(self, number: int, position: int | float) -> float:
        """The score of ``position`` (1..points) on rating item ``number``; a slider's of its value."""
        if self.items[number - 1].kind == "slider":
            return SLIDER_MAX - float(position) if number in self.reverse else float(position)
        if not 1 <= position <= self.points:
            raise ValueError(f"{self.name} item {number}: position {position} is not in 1..{self.points}")
        index = self.points - int(position) if number in self.reverse else int(position) - 1
        return self.values[index]

    def position_for(self, number: int, score: float) -> int:
        """The position whose score is nearest ``score`` on rating item ``number`` (the inverse of :meth:`item_score`)."""
        best = min(range(self.points), key=lambda i: abs(self.values[i] - score))
        return self.points - best if number in self.reverse else best + 1

    def scores(self, answers: Mapping[int, int | float]) -> dict[str, float | None]:
        """Each subscale's score from ``{item number: position}`` (a slider's: its value)."""
        raw: dict[str, float | None] = {}
        for name, numbers in self.subscales:
            if not all(n in answers for n in numbers):
                raw[name] = None
                continue
            values = [self.item_score(n, answers[n]) for n in numbers]
            raw[name] = sum(values) / len(values) if self.score == "mean" else float(sum(values))
        weights = dict(self.weights)
        out = {k: None if v is None else v * weights.get(k, 1.0) for k, v in raw.items()}
        for name, parts, weight in self.composites:
            got = [raw[p] for p in parts]
            out[name] = None if any(v is None for v in got) else weight * sum(v for v in got if v is not None)
        return out

    @property
    def scales(self) -> tuple[str, ...]:
        """Every score it gives: its subscales, then its composites."""
        return tuple(n for n, _ in self.subscales) + tuple(n for n, _, _ in self.composites)


def _numbers(t: Table, key: str, n_items: int, default: object = ...) -> tuple[int, ...]:
    raw = t.raw(key, default)
    if not isinstance(raw, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in raw):
        raise t.fail(key, f"expected a list of item numbers, got {raw!r}", f"write e.g. [1, 3] (items are numbered 1..{n_items})")
    bad = [v for v in raw if not 1 <= v <= n_items]
    if bad:
        raise t.fail(key, f"item {bad[0]} does not exist", f"items are numbered 1..{n_items} in the order of [[items]]")
    if len(set(raw)) != len(raw):
        raise t.fail(key, "an item is named twice", "name each item once")
    return tuple(raw)


def _reverse(t: Table, items: tuple[Item, ...]) -> tuple[int, ...]:
    numbers = _numbers(t, "reverse", len(items), [])
    bad = [k for k in numbers if items[k - 1].kind not in SCORED_TYPES]
    if bad:
        raise t.fail("reverse", f"item {bad[0]} is a {items[bad[0] - 1].kind} item", "reverse scale and slider items only")
    return numbers


def _strings(t: Table, key: str, default: object = ...) -> tuple[str, ...]:
    raw = t.raw(key, default)
    if not isinstance(raw, list) or not all(isinstance(v, str) for v in raw):
        raise t.fail(key, f"expected a list of strings, got {raw!r}", 'write e.g. ["not at all", "extremely"]')
    return tuple(raw)


def _items(t: Table, anchored: bool) -> tuple[Item, ...]:
    raw = t.raw("items")
    if not isinstance(raw, list) or not raw:
        raise t.fail("items", "expected at least one [[items]] table", "add [[items]] with text (and left, right for a differential)")
    items = []
    for i, entry in enumerate(raw):
        it = Table(entry, f"items[{i}]", t.origin)
        kind = it.string("type", "scale", choices=ITEM_TYPES)
        left, right = it.string("left", ""), it.string("right", "")
        text = it.string("text", "" if left else ...)
        extra: dict[str, object] = {}
        if kind == "choice":
            options = _strings(it, "options")
            if len(options) < 2 or len(set(options)) != len(options):
                raise it.fail("options", f"{len(options)} options" if len(options) < 2 else "an option is named twice",
                              'give two or more different options, e.g. options = ["yes", "no"]')  # fmt: skip
            extra["options"] = options
        elif kind == "number":
            integer = it.boolean("integer", False)
            lo = it.integer("min") if integer else it.number("min")
            hi = it.integer("max") if integer else it.number("max")
            if not lo < hi:
                raise it.fail("max", f"{hi:g} is not above min {lo:g}", "give min < max (the range a valid answer lies in)")
            extra.update(lo=float(lo), hi=float(hi), integer=integer)
        elif kind == "text":
            extra["max_chars"] = it.integer("max_chars", 500, lo=1, hi=MAX_TEXT_CHARS)
        it.done()
        if bool(left) != bool(right):
            raise it.fail("right" if left else "left", "a differential needs both anchors", "give left and right, or neither")
        if kind == "scale" and not left and not anchored:
            raise it.fail("left", "no anchors for this item", "give left and right, or anchors = [...] for the questionnaire")
        if kind in ("number", "choice", "text") and left:
            raise it.fail("left", f"a {kind} item has no anchors", "give anchors to scale and slider items only")
        items.append(Item(number=i + 1, text=text, left=left, right=right, kind=kind, **extra))  # type: ignore[arg-type]
    return tuple(items)


def _scale(t: Table) -> tuple[int, list[float], tuple[str, ...]]:
    """The rating scale's ``points``, ``values`` and ``anchors``: only a questionnaire with scale items has one."""
    rated = any(entry.get("type", "scale") == "scale" for entry in t.raw("items", []) if isinstance(entry, dict))
    points = t.integer("points", lo=2, hi=MAX_POINTS) if rated or t.has("points") else 0
    values = t.raw("values", [] if not points else ...)
    if (
        not isinstance(values, list)
        or len(values) != points
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    ):
        raise t.fail(
            "values", f"expected {points} numbers (one per position), got {values!r}", f"write e.g. values = {list(range(1, points + 1))}"
        )
    anchors = _strings(t, "anchors", [])
    if anchors and len(anchors) not in (2, points):
        raise t.fail("anchors", f"{len(anchors)} labels", f"give 2 (the ends) or {points} (every position)")
    return points, values, anchors


def load(path: Path) -> Questionnaire:
    """Read and check one questionnaire file; errors name the file, the field and the fix."""
    origin = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{origin}: no such questionnaire file; questionnaires are studies/questionnaires/NAME.toml") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{origin}: not valid TOML ({exc})") from None
    t = Table(data, "", origin)
    name = t.string("name")
    if name != path.stem:
        raise t.fail("name", f"{name!r} differs from the file's name {path.stem!r}", f'write name = "{path.stem}"')
    points, values, anchors = _scale(t)
    items = _items(t, bool(anchors))
    n = len(items)
    scored = [it.number for it in items if it.kind in SCORED_TYPES]
    sub = t.table("subscales", {} if not scored else ...)
    assert sub is not None
    subscales = tuple((key, _numbers(sub, key, n)) for key in sorted(sub.data))
    for key, numbers in subscales:
        unscored = [k for k in numbers if items[k - 1].kind not in SCORED_TYPES]
        if unscored:
            raise sub.fail(key, f"item {unscored[0]} is a {items[unscored[0] - 1].kind} item, which has no score",
                           "name scale and slider items only (the others are stored, not scored)")  # fmt: skip
    sub.done()
    if scored and not subscales:
        raise t.fail("subscales", "no subscale", f"add e.g. total = {scored}")
    names = {k for k, _ in subscales}
    w = t.table("weights", {})
    assert w is not None
    weights = tuple((k, w.number(k, lo=0.0, hi=1000.0)) for k in sorted(w.data))
    for k, _ in weights:
        if k not in names:
            raise w.fail(k, "no such subscale", f"weigh one of {', '.join(sorted(names))}")
    w.done()
    comp = t.table("composites", {})
    assert comp is not None
    composites = []
    for k in sorted(comp.data):
        c = comp.table(k)
        assert c is not None
        parts = _strings(c, "subscales")
        bad = [p for p in parts if p not in names]
        if bad or not parts:
            raise c.fail("subscales", f"no subscale {bad[0]!r}" if bad else "empty", f"name some of {', '.join(sorted(names))}")
        composites.append((k, parts, c.number("weight", 1.0, lo=0.0, hi=1000.0)))
        c.done()
        if k in names:
            raise comp.fail(k, "a subscale of that name exists", "give the composite another name")
    comp.done()
    q = Questionnaire(
        name=name,
        title=t.string("title"),
        source=t.string("source"),
        instructions=t.string("instructions"),
        points=points,
        values=tuple(float(v) for v in values),
        anchors=anchors,
        items=items,
        reverse=frozenset(_reverse(t, items)),
        subscales=subscales,
        score=t.string("score", "mean", choices=SCORE_RULES),
        file=origin,
        weights=weights,
        composites=tuple(composites),
        polarity=t.string("polarity", choices=POLARITIES) if subscales else t.string("polarity", "positive", choices=POLARITIES),
        construct=t.string("construct", name),
    )
    t.done()
    return q
