"""Questionnaires as data (``studies/questionnaires/*.toml``) and their scoring as the source says.

A questionnaire is a list of items answered on one scale of ``points`` positions. An answer is
stored raw: the position chosen, 1 at the left (or lowest) anchor to ``points`` at the right. Its
score is ``values[position - 1]`` (the file says which value each position has), read from the
other end for a reverse-keyed item (``reverse``, 1-based item numbers). A subscale's score is the
mean (or sum) of its items' scores; a subscale with an unanswered item has no score (None).

Every questionnaire states its direction as data: ``polarity = "positive"`` when a higher score is
the better pole (more trust, more acceptance), ``"negative"`` when it is the worse one (more
workload, more sickness: the NASA-TLX, the SSQ). ``construct`` names what it measures (default: its
name); the virtual cohort answers each construct from its own latent in the right direction
(:mod:`coop_sim.study.responses`), and the report says which way is better.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from coop_sim.contracts.errors import ScenarioError
from coop_sim.scenario.toml_table import Table

SCORE_RULES = ("mean", "sum")
POLARITIES = ("positive", "negative")
#: The most positions a scale may have: 21 is the NASA-TLX's line of 20 intervals (0-100 in steps of 5).
MAX_POINTS = 21


@dataclass(frozen=True, slots=True, kw_only=True)
class Item:
    number: int
    """1-based, the order in which the items are shown (and in the source)."""
    text: str
    left: str = ""
    """A semantic differential's left and right anchors (empty: the questionnaire's ``anchors``)."""
    right: str = ""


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

    def item_score(self, number: int, position: int) -> float:
        """The score of ``position`` (1..points) on item ``number``."""
        if not 1 <= position <= self.points:
            raise ValueError(f"{self.name} item {number}: position {position} is not in 1..{self.points}")
        index = self.points - position if number in self.reverse else position - 1
        return self.values[index]

    def position_for(self, number: int, score: float) -> int:
        """The position whose score is nearest ``score`` on item ``number`` (the inverse of :meth:`item_score`)."""
        best = min(range(self.points), key=lambda i: abs(self.values[i] - score))
        return self.points - best if number in self.reverse else best + 1

    def scores(self, answers: Mapping[int, int]) -> dict[str, float | None]:
        """Each subscale's score from ``{item number: position}``."""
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
        left, right = it.string("left", ""), it.string("right", "")
        text = it.string("text", "" if left else ...)
        it.done()
        if bool(left) != bool(right):
            raise it.fail("right" if left else "left", "a differential needs both anchors", "give left and right, or neither")
        if not left and not anchored:
            raise it.fail("left", "no anchors for this item", "give left and right, or anchors = [...] for the questionnaire")
        items.append(Item(number=i + 1, text=text, left=left, right=right))
    return tuple(items)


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
    points = t.integer("points", lo=2, hi=MAX_POINTS)
    values = t.raw("values")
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
    items = _items(t, bool(anchors))
    n = len(items)
    sub = t.table("subscales")
    assert sub is not None
    subscales = tuple((key, _numbers(sub, key, n)) for key in sorted(sub.data))
    sub.done()
    if not subscales:
        raise t.fail("subscales", "no subscale", f"add e.g. total = {list(range(1, n + 1))}")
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
        reverse=frozenset(_numbers(t, "reverse", n, [])),
        subscales=subscales,
        score=t.string("score", "mean", choices=SCORE_RULES),
        file=origin,
        weights=weights,
        composites=tuple(composites),
        polarity=t.string("polarity", choices=POLARITIES),
        construct=t.string("construct", name),
    )
    t.done()
    return q
