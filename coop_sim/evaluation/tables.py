"""Small helpers of the evaluations and the report: quartile summaries, Markdown blocks."""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable
from pathlib import Path


def median_iqr(values: Iterable[float | None]) -> str:
    """ "median [Q1, Q3]" of the finite values ("-" when there are none)."""
    v = sorted(x for x in values if x is not None and math.isfinite(x))
    if not v:
        return "-"
    if len(v) == 1:
        return f"{v[0]:.2f}"
    q = statistics.quantiles(v, n=4)
    return f"{statistics.median(v):.2f} [{q[0]:.2f}, {q[2]:.2f}]"


def update_markdown_block(path: Path, name: str, text: str) -> None:
    """Replace the text between ``<!-- name:begin -->`` and ``<!-- name:end -->`` (appended if absent)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    doc = path.read_text() if path.exists() else ""
    block = f"{begin}\n{text}\n{end}"
    if begin in doc and end in doc:
        doc = doc[: doc.index(begin)] + block + doc[doc.index(end) + len(end) :]
    else:
        doc += "\n" + block + "\n"
    path.write_text(doc)
