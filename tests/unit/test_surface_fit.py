"""``coop-sim bridge lsl --calibrate``: the ``[surface] homography`` from four measured corners.
Against a known perspective homography: the fit recovers it, and the table the command prints,
pasted into a mapping, puts the stream's raw points where that homography puts them."""

from __future__ import annotations

import numpy as np
import pytest

from coop_sim.bridges import lsl as lsl_bridge
from coop_sim.contracts.errors import ConfigError
from coop_sim.human import surface_fit
from coop_sim.human.lsl_mapping import combined_point, load_mapping, normalised

#: A camera that sees the panel in perspective: tilted, shifted, foreshortened to the right.
KNOWN = np.array([[1.35, 0.12, -0.21], [-0.08, 1.52, -0.17], [0.31, -0.05, 0.94]])
KNOWN = KNOWN / KNOWN[2, 2]

MAPPING = """
[stream]
name = "Gaze"

[channels]
x = 0
y = 1

[coordinates]
units = "pixels"
width_px = 1920
height_px = 1080
origin = "bottom-left"
"""


def apply(h: np.ndarray, p: tuple[float, float]) -> tuple[float, float]:
    x, y, w = h @ np.array([p[0], p[1], 1.0])
    return x / w, y / w


def test_four_corners_give_the_known_homography_back() -> None:
    inverse = np.linalg.inv(KNOWN)
    measured = [apply(inverse, c) for c in surface_fit.CORNERS]  # where the tracker sees the corners
    result = surface_fit.fit(measured)
    assert np.allclose(np.array(result.homography), KNOWN, atol=1e-9), result.homography
    assert result.max_residual < 1e-9
    for p in [(0.3, 0.4), (0.8, 0.15), (0.5, 0.5)]:
        assert np.allclose(apply(np.array(result.homography), p), apply(KNOWN, p), atol=1e-9)


def test_more_points_with_noise_are_fitted_in_least_squares() -> None:
    rng = np.random.default_rng(7)
    targets = [(u, v) for u in (0.0, 0.5, 1.0) for v in (0.0, 0.5, 1.0)]
    inverse = np.linalg.inv(KNOWN)
    measured = [
        (x + dx, y + dy) for (x, y), (dx, dy) in zip([apply(inverse, t) for t in targets], rng.normal(0, 1e-3, (9, 2)), strict=True)
    ]
    result = surface_fit.fit(measured, targets)
    assert 1e-4 < result.max_residual < 1e-2, result.max_residual  # noise of 1e-3: seen, and small
    assert np.allclose(apply(np.array(result.homography), (0.4, 0.6)), apply(KNOWN, (0.4, 0.6)), atol=5e-3)


def test_the_printed_table_pasted_into_the_mapping_maps_raw_pixels(tmp_path, capsys) -> None:
    """In the stream's own units (pixels, origin bottom left): the command applies the mapping's
    coordinates before the fit, as the bridge does before the homography."""
    path = tmp_path / "tracker.toml"
    path.write_text(MAPPING)
    m = load_mapping(path)
    inverse = np.linalg.inv(KNOWN)
    raw = []
    for c in surface_fit.CORNERS:  # the normalised point the tracker gives at each corner, as raw pixels
        x, y = apply(inverse, c)
        raw.append((x * 1920, (1 - y) * 1080))
    points = " ".join(f"{float(x)!r},{float(y)!r}" for x, y in raw)
    assert lsl_bridge.main(["--calibrate", points, "--mapping", str(path)]) == 0
    out = capsys.readouterr()
    assert out.out.startswith("[surface]\nhomography = [[") and "4 points fitted" in out.err, out
    path.write_text(MAPPING + "\n" + out.out)
    pasted = load_mapping(path)
    for px in [(700.0, 300.0), (1500.0, 900.0), (960.0, 540.0)]:
        want = apply(KNOWN, normalised(m, *px))  # type: ignore[arg-type]
        got = combined_point(pasted, list(px))
        if 0 <= want[0] <= 1 and 0 <= want[1] <= 1:
            assert got is not None and np.allclose(got, want, atol=1e-6), (px, got, want)
        else:
            assert got is None, (px, got, want)  # off the surface: on no panel
    assert sum(combined_point(pasted, list(px)) is not None for px in [(700.0, 300.0), (1500.0, 900.0), (960.0, 540.0)]) >= 2


@pytest.mark.parametrize(
    ("points", "says"),
    [
        ("0,0 0.5,0.5 1,1 0,1", "points 1, 2 and 3 lie on one line"),
        ("0,0 1,0 1,1", "give 4 or more measured points"),
        ("0,0 1,0 1,1 zero,1", "'zero,1' is not a point X,Y"),
        ("0,0 1,0 1,1 nan,1", "'nan,1' is not a finite point"),
    ],
)
def test_points_that_cannot_give_a_homography_are_refused_in_one_line(points: str, says: str, capsys) -> None:
    assert lsl_bridge.main(["--calibrate", points]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1, err
    with pytest.raises(ConfigError, match="lie on one line"):
        surface_fit.fit([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 0), (0.5, 0), (1, 0), (0, 1)])
