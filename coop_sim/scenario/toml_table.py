"""Reading TOML tables with typed accessors, dotted-path overrides and variant sampling.

Every error names the file, the field and the fix (:class:`ScenarioError`).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from typing import Any

import numpy as np

from coop_sim.contracts.errors import ScenarioError


class Table:
    """Typed access to one TOML table; collects the keys used so unknown ones can be reported."""

    def __init__(self, data: Any, path: str, origin: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{origin}: {path or 'the file'} must be a table, got {type(data).__name__} {data!r}")
        self.data = data
        self.path = path
        self.origin = origin
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, problem: str, fix: str) -> ScenarioError:
        return ScenarioError(f"{self.origin}: {self.where(key)}: {problem}; {fix}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.fail(key, "missing", f"add `{key} = ...` to the [{self.path or 'top level'}] table")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, lo: float | None = None, hi: float | None = None, unit: str = "") -> Any:
        """A finite float in [lo, hi] (or the default, which may be None)."""
        value = self.raw(key, default)
        if value is None:
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number{' in ' + unit if unit else ''}, got {value!r}", "write a plain number")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}", "write a finite number")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(key, f"{value:g}{unit} is out of range", f"use a value in [{lo:g}, {hi:g}]{unit}")
        return value

    def integer(self, key: str, default: Any = ..., *, lo: int | None = None, hi: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {value!r}", "write a whole number without a decimal point")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(key, f"{value} is out of range", f"use a value in [{lo}, {hi}]")
        return value

    def string(self, key: str, default: Any = ..., *, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {value!r}", 'write it in quotes, e.g. "..."')
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise self.fail(key, f"unknown value {value!r}", f"{hint}use one of {', '.join(choices)}")
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {value!r}", "write true or false")
        return value

    def table(self, key: str, default: Any = ...) -> Table | None:
        value = self.raw(key, default)
        if value is None:
            return None
        return Table(value, self.where(key), self.origin)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            key = unknown[0]
            close = difflib.get_close_matches(key, sorted(self.used), n=1)
            hint = f"did you mean `{close[0]}`?" if close else f"known keys: {', '.join(sorted(self.used))}"
            raise self.fail(key, "unknown key", hint)


# --------------------------------------------------------------------------- paths and variants


def _split(path: str) -> list[str]:
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise ScenarioError(f"bad parameter path {path!r}: use dotted keys such as ego.speed_mps or actors.car.rel_s_m")
    return parts


def _walk(raw: dict[str, Any], parts: list[str], path: str, origin: str) -> tuple[Any, str | int]:
    """The container holding the last key of ``parts`` and that key (lists indexed by id or number)."""
    node: Any = raw
    for i, part in enumerate(parts[:-1]):
        node = _child(node, part, ".".join(parts[: i + 1]), path, origin)
    last = parts[-1]
    if isinstance(node, list):
        return node, _list_index(node, last, path, origin)
    if not isinstance(node, dict):
        raise ScenarioError(f"{origin}: {path}: {'.'.join(parts[:-1])} is not a table")
    return node, last


def _list_index(node: list[Any], part: str, path: str, origin: str) -> int:
    if part.isdigit() and int(part) < len(node):
        return int(part)
    for i, item in enumerate(node):
        if isinstance(item, dict) and item.get("id") == part:
            return i
    ids = [str(item.get("id", i)) if isinstance(item, dict) else str(i) for i, item in enumerate(node)]
    raise ScenarioError(f"{origin}: {path}: no entry {part!r}; use an index 0..{len(node) - 1} or an id ({', '.join(ids)})")


def _child(node: Any, part: str, so_far: str, path: str, origin: str) -> Any:
    if isinstance(node, list):
        return node[_list_index(node, part, path, origin)]
    if isinstance(node, dict):
        # a missing table is created; validation then reports any key that does not belong there
        return node.setdefault(part, {})
    raise ScenarioError(f"{origin}: {path}: {so_far} is not a table; check the path")


def set_path(raw: dict[str, Any], path: str, value: Any, origin: str) -> None:
    """Set a dotted path (``actors.car.speed_mps``, ``manoeuvres.0.trigger.max_ttc_s``)."""
    container, key = _walk(raw, _split(path), path, origin)
    container[key] = value  # type: ignore[index]


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (``ego.speed_mps=25``, ``name="x"``, ``background.speed_range_mps=[20,30]``)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key=value, e.g. --set ego.speed_mps=25")
    key, value_text = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {value_text}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text  # a bare word is taken as a string
    return key, value


def sample_variant(raw: dict[str, Any], variant: int, origin: str) -> dict[str, Any]:
    """Sample the ``[variants]`` ranges with seed ``variant`` (0: nominal); returns path -> value.

    A range ``[lo, hi]`` of numbers is sampled uniformly (integers if both ends are integers);
    ``{ choices = [...] }`` picks one entry. A key of several paths joined by ``+`` sets all of them
    to the one sampled value (e.g. a vehicle's speed and desired speed).
    """
    spec = raw.get("variants", {})
    if not isinstance(spec, dict):
        raise ScenarioError(f"{origin}: variants: must be a table of path = [lo, hi]")
    if variant == 0 or not spec:
        return {}
    rng = np.random.default_rng([variant, 0xC0])
    out: dict[str, Any] = {}
    for path in sorted(spec):
        rule = spec[path]
        if isinstance(rule, dict) and set(rule) == {"choices"} and isinstance(rule["choices"], list) and rule["choices"]:
            out[path] = rule["choices"][int(rng.integers(len(rule["choices"])))]
        elif (
            isinstance(rule, list)
            and len(rule) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in rule)
            and rule[0] <= rule[1]
        ):
            lo, hi = rule
            if isinstance(lo, int) and isinstance(hi, int):
                out[path] = int(rng.integers(lo, hi + 1))
            else:
                out[path] = float(rng.uniform(lo, hi))
        else:
            raise ScenarioError(f"{origin}: variants.{path}: expected [lo, hi] with lo <= hi or {{ choices = [...] }}, got {rule!r}")
    return {single: value for joined, value in out.items() for single in joined.split("+")}
