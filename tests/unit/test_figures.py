"""The report's figures as a paper takes them: SVG text as text (editable labels), legends beside
the axes and clear of the data, no empty slot for a mode without runs."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

import coop_sim
from coop_sim.evaluation import figures
from coop_sim.evaluation.tables import PairedDifference
from coop_sim.revision import revision


@pytest.fixture
def drawn(monkeypatch) -> list[Any]:
    """The figures as drawn (their legend and axes measured before ``_save`` closes them)."""
    kept: list[Any] = []
    save = figures._save

    def keep(fig: Any, path: Path, rows: list[dict[str, Any]]) -> figures.Figure:
        fig.canvas.draw()
        kept.append(
            {
                "axes": [ax.get_window_extent() for ax in fig.axes],
                "legends": [ax.get_legend().get_window_extent() for ax in fig.axes if ax.get_legend() is not None],
                "ticks": [[t.get_text() for t in ax.get_xticklabels()] for ax in fig.axes],
            }
        )
        return save(fig, path, rows)

    monkeypatch.setattr(figures, "_save", keep)
    return kept


def runs_without_reactive() -> dict[str, list[Any]]:
    rows = [("s2", mode, seed, 2.0 + seed * 0.3 + (mode == "cooperative")) for mode in ("automated", "cooperative") for seed in range(3)]
    return {
        "scenario": [r[0] for r in rows], "mode": [r[1] for r in rows], "seed": [r[2] for r in rows],
        "peak_decel_mps2": [r[3] for r in rows], "status": ["ok"] * len(rows),
    }  # fmt: skip


def test_svg_text_is_text_and_a_mode_without_runs_has_no_slot(tmp_path, drawn) -> None:
    fig = figures.plot_distributions(runs_without_reactive(), tmp_path / "dist.png")
    svg = (tmp_path / fig.svg).read_text()
    texts = re.findall(r"<text[^>]*>([^<]*)</text>", svg)
    assert "automated" in texts and "peak deceleration (m/s^2)" in texts, texts
    assert not re.search(r'<path id="[A-Za-z]+-[0-9a-f]+"', svg), "text drawn as glyph paths"
    assert drawn[0]["ticks"] == [["automated\nn = 3", "cooperative\nn = 3"]], drawn[0]["ticks"]
    made = f"coop-sim {coop_sim.__version__} (revision {revision()})"
    assert made in svg and revision() != "unknown", "the SVG names the code that made it"
    assert made in Image.open(tmp_path / fig.png).info["Software"], "and so does the PNG"


def test_the_paired_legend_stands_beside_the_axes(tmp_path, drawn) -> None:
    pair = PairedDifference(n=4, mean=-0.8, low=-1.2, high=-0.4, differences=(-0.5, -0.9, -1.1, -0.7))
    figures.plot_paired({("cooperative", "automated"): {"s1": pair, "s2": pair}}, tmp_path / "paired.png", "percentile bootstrap")
    (axes,), (legend,) = drawn[0]["axes"], drawn[0]["legends"]
    assert legend.x0 >= axes.x1, (legend, axes)


def test_the_sweep_legends_stand_beside_the_axes(tmp_path, drawn) -> None:
    sweep = {"scenario": ["s1", "s1", "s2", "s2"], "press_minus_cut_in_s": [-1.0, 0.0, -1.0, 0.0], "benefit_mps2": [1.0, 0.2, 1.4, 0.1]}
    figures.plot_sweep(sweep, tmp_path / "sweep.png")
    (axes,), (legend,) = drawn[0]["axes"], drawn[0]["legends"]
    assert legend.x0 >= axes.x1, (legend, axes)
