"""Statistics of the evaluations and the report, and Markdown blocks.

One quantile definition everywhere: numpy's ``linear`` (type 7 of Hyndman & Fan, the default of
numpy, pandas, Polars and DuckDB's ``quantile_cont``). Intervals of paired differences: a
percentile bootstrap of the mean (``scipy.stats.bootstrap``, :data:`BOOTSTRAP`), seeded, so the
report and ``docs/ANALYSIS.md`` print the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from coop_sim import atomic

QUANTILE_METHOD = "linear"
#: scipy.stats.bootstrap settings of every interval the report shows.
BOOTSTRAP = {"confidence_level": 0.95, "n_resamples": 9999, "method": "percentile"}
BOOTSTRAP_SEED = 0


def finite(values: Iterable[float | None]) -> np.ndarray:
    return np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)


def quartiles(values: Iterable[float | None]) -> tuple[float, float, float, int]:
    """(Q1, median, Q3, n) of the finite values with numpy's linear quantiles (NaN, n = 0 if none)."""
    v = finite(values)
    if not v.size:
        return math.nan, math.nan, math.nan, 0
    q1, med, q3 = np.quantile(v, [0.25, 0.5, 0.75], method="linear")
    return float(q1), float(med), float(q3), int(v.size)


def median_iqr(values: Iterable[float | None], *, show_n: bool = False) -> str:
    """ "median [Q1, Q3]" of the finite values with numpy's linear quantiles, "(n = k)" appended if
    ``show_n`` ("-" when there are none)."""
    q1, med, q3, n = quartiles(values)
    if n == 0:
        return "-"
    text = f"{med:.2f}" if n == 1 else f"{med:.2f} [{q1:.2f}, {q3:.2f}]"
    return f"{text} (n = {n})" if show_n else text


@dataclass(frozen=True, slots=True)
class PairedDifference:
    """Mean of per-seed differences with its bootstrap interval."""

    n: int
    mean: float
    low: float
    high: float
    differences: tuple[float, ...]

    def text(self, unit: str = "") -> str:
        if self.n == 0:
            return "-"
        u = f" {unit}" if unit else ""
        if self.n == 1 or not math.isfinite(self.low):
            return f"{self.mean:+.2f}{u} (n = {self.n})"
        return f"{self.mean:+.2f}{u} [{self.low:+.2f}, {self.high:+.2f}] (n = {self.n})"


def bootstrap_mean(differences: Sequence[float]) -> PairedDifference:
    """The mean of ``differences`` and its 95 % percentile-bootstrap interval (:data:`BOOTSTRAP`)."""
    d = finite(differences)
    if d.size == 0:
        return PairedDifference(0, math.nan, math.nan, math.nan, ())
    if d.size == 1 or np.all(d == d[0]):
        return PairedDifference(int(d.size), float(d.mean()), float(d.mean()), float(d.mean()), tuple(map(float, d)))
    res = stats.bootstrap((d,), np.mean, rng=np.random.default_rng(BOOTSTRAP_SEED), **BOOTSTRAP)  # type: ignore[arg-type]
    ci = res.confidence_interval
    return PairedDifference(int(d.size), float(d.mean()), float(ci.low), float(ci.high), tuple(map(float, d)))


def update_markdown_block(path: Path, name: str, text: str) -> None:
    """Replace the text between ``<!-- name:begin -->`` and ``<!-- name:end -->`` (appended if absent)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    doc = path.read_text() if path.exists() else ""
    block = f"{begin}\n{text}\n{end}"
    if begin in doc and end in doc:
        doc = doc[: doc.index(begin)] + block + doc[doc.index(end) + len(end) :]
    else:
        doc += "\n" + block + "\n"
    atomic.write_text(path, doc)
