"""The LSL mapping files (human/lsl_mapping.py): channels by label or index, origins and flips,
pixels, two eyes combined, validity without a valid channel, a surface by homography, markers as
presses; and every shipped example loads and says whose layout it follows."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from coop_sim.contracts.errors import ConfigError
from coop_sim.human.display import Display
from coop_sim.human.lsl_mapping import button_from_marker, combined_point, gaze_from_sample, load_mapping, panel_of, resolve
from tests.helpers import REPO

DISPLAY = Display()
NAN = math.nan
EXAMPLES = sorted((REPO / "gaze" / "lsl").glob("*.toml"))


def mapping(tmp_path: Path, text: str, labels: list[str | None] | None = None):
    p = tmp_path / "m.toml"
    p.write_text(text)
    m = load_mapping(p)
    return resolve(m, labels) if labels is not None else m


ONE_EYE = '[stream]\ntype = "Gaze"\n[channels]\nx = 0\ny = 1\n[display]\npanel = "centre"\n'
TWO_EYES = """[stream]
name = "Tobii"
[eyes]
combine = "{combine}"
left = {{ x = "lx", y = "ly", confidence = "lc" }}
right = {{ x = "rx", y = "ry", confidence = "rc" }}
[display]
panel = "centre"
"""
EYE_LABELS: list[str | None] = ["lx", "ly", "lc", "rx", "ry", "rc"]


def test_every_shipped_example_loads_and_names_where_its_layout_comes_from() -> None:
    assert {p.stem for p in EXAMPLES} >= {"coop_sim", "tobii_pro", "pupil_capture_surface", "gazepoint", "monitor_xy", "button_box"}
    for path in EXAMPLES:
        load_mapping(path)
        header = [ln for ln in path.read_text().splitlines() if ln.startswith("#")]
        assert len(header) >= 3, f"{path.name}: a header comment says whose layout it follows"
    for stem, source in (("tobii_pro", "App-TobiiPro"), ("pupil_capture_surface", "App-PupilLabs"), ("gazepoint", "LSLGazepoint")):
        assert source in (REPO / "gaze" / "lsl" / f"{stem}.toml").read_text(), stem


def test_channels_by_label_become_indices_and_a_missing_label_lists_the_streams() -> None:
    m = load_mapping(REPO / "gaze" / "lsl" / "gazepoint.toml")
    r = resolve(m, ["FPOGX", "FPOGY", "FPOGS", "FPOGD", "FPOGID", "FPOGV"])
    assert (r.eyes[0].x, r.eyes[0].y, r.valid) == (0, 1, 5)
    with pytest.raises(ConfigError, match=r"no channel labelled 'FPOGV' \(its labels: 'FPOGX', 'FPOGY'\)"):
        resolve(m, ["FPOGX", "FPOGY", None])
    with pytest.raises(ConfigError, match="channel 1 of the gaze stream does not exist"):
        resolve(load_mapping(REPO / "gaze" / "lsl" / "monitor_xy.toml"), [None])


def test_origin_bottom_left_flip_x_and_pixels(tmp_path) -> None:
    top = mapping(tmp_path, ONE_EYE)
    assert combined_point(top, [0.25, 0.2]) == (0.25, 0.2)
    bottom = mapping(tmp_path, ONE_EYE + '[coordinates]\norigin = "bottom-left"\nflip_x = true\n')
    assert combined_point(bottom, [0.25, 0.2]) == pytest.approx((0.75, 0.8))
    px = mapping(tmp_path, ONE_EYE + '[coordinates]\nunits = "pixels"\nwidth_px = 2560\nheight_px = 1440\n')
    assert combined_point(px, [1280, 360]) == pytest.approx((0.5, 0.25))
    m = gaze_from_sample(px, [1280, 360], 1.0, 0, DISPLAY, 0)
    assert m is not None and (m["panel"], m["x_px"], m["y_px"], m["valid"]) == ("centre", 960.0, 270.0, True)


def test_without_a_valid_channel_nan_and_points_off_the_panel_are_invalid(tmp_path) -> None:
    m = mapping(tmp_path, ONE_EYE)
    for sample in ([NAN, 0.5], [0.5, math.inf], [1.2, 0.5], [0.5, -0.01]):
        msg = gaze_from_sample(m, sample, 1.0, 0, DISPLAY, 0)
        assert msg is not None and msg["valid"] is False and (msg["x_px"], msg["y_px"]) == (0.0, 0.0), sample


def test_a_valid_channel_and_the_confidence_floor_decide_too(tmp_path) -> None:
    m = mapping(tmp_path, ONE_EYE.replace("y = 1\n", "y = 1\nvalid = 2\nconfidence = 3\n") + "[quality]\nmin_confidence = 0.5\n")
    assert combined_point(m, [0.5, 0.5, 1, 0.9]) == (0.5, 0.5)
    assert combined_point(m, [0.5, 0.5, 0, 0.9]) is None, "the tracker lost the eyes"
    assert combined_point(m, [0.5, 0.5, 1, 0.4]) is None, "below min_confidence"
    assert combined_point(m, [0.5, 0.5, 1, NAN]) is None


@pytest.mark.parametrize(
    ("combine", "sample", "expected"),
    [
        ("left", [0.2, 0.4, 0.9, 0.6, 0.6, 0.95], (0.2, 0.4)),
        ("right", [0.2, 0.4, 0.9, 0.6, 0.6, 0.95], (0.6, 0.6)),
        ("average", [0.2, 0.4, 0.9, 0.6, 0.6, 0.95], (0.4, 0.5)),
        ("average", [NAN, NAN, 0.9, 0.6, 0.6, 0.95], (0.6, 0.6)),  # one eye lost: the other
        ("best", [0.2, 0.4, 0.9, 0.6, 0.6, 0.95], (0.6, 0.6)),
        ("best", [0.2, 0.4, 0.9, NAN, 0.6, 0.95], (0.2, 0.4)),  # the better eye is not valid
        ("left", [NAN, 0.4, 0.9, 0.6, 0.6, 0.95], None),
        ("average", [NAN, NAN, 0.9, NAN, NAN, 0.95], None),
    ],
)
def test_two_eyes_combine(tmp_path, combine, sample, expected) -> None:
    m = mapping(tmp_path, TWO_EYES.format(combine=combine), EYE_LABELS)
    got = combined_point(m, sample)
    assert got == (pytest.approx(expected) if expected else None)


def test_best_needs_a_confidence_per_eye(tmp_path) -> None:
    with pytest.raises(ConfigError, match=r"\[eyes\] left confidence is needed with combine = \"best\""):
        mapping(tmp_path, TWO_EYES.format(combine="best").replace(', confidence = "lc"', ""))


def test_a_scene_camera_point_reaches_the_surface_by_its_homography(tmp_path) -> None:
    # the panel fills the middle 80 % of the camera image: surface = (camera - 0.1) / 0.8
    h = "[surface]\nhomography = [[1.25, 0.0, -0.125], [0.0, 1.25, -0.125], [0.0, 0.0, 1.0]]\n"
    m = mapping(tmp_path, ONE_EYE + '[coordinates]\norigin = "bottom-left"\n' + h)
    assert combined_point(m, [0.5, 0.5]) == pytest.approx((0.5, 0.5))
    assert combined_point(m, [0.14, 0.86]) == pytest.approx((0.05, 0.05)), "near the panel's top left corner (y up in the camera)"
    assert combined_point(m, [0.05, 0.5]) is None, "beside the panel"
    singular = mapping(tmp_path, ONE_EYE + "[surface]\nhomography = [[1, 0, 0], [0, 1, 0], [0, 0, 0]]\n")
    assert combined_point(singular, [0.5, 0.5]) is None


def test_the_panel_by_channel_name_or_index(tmp_path) -> None:
    by_channel = load_mapping(REPO / "gaze" / "lsl" / "coop_sim.toml")
    assert [panel_of(by_channel, [k, 0.5, 0.5, 1, 1], DISPLAY) for k in (0, 1, 2, 3, NAN)] == [0, 1, 2, None, None]
    assert panel_of(mapping(tmp_path, ONE_EYE), [0.5, 0.5], DISPLAY) == 1
    assert panel_of(mapping(tmp_path, ONE_EYE.replace('"centre"', '"rear"')), [0.5, 0.5], DISPLAY) is None
    assert gaze_from_sample(mapping(tmp_path, ONE_EYE.replace('"centre"', "2")), [0.5, 0.5], 1.0, 0, DISPLAY, 0)["panel"] == "right"  # type: ignore[index]


def test_markers_that_are_presses(tmp_path) -> None:
    m = mapping(tmp_path, '[buttons]\ntype = "Markers"\npress = ["press", "wheel-left"]\n')
    assert m.stream is None and m.buttons is not None
    press = button_from_marker(m.buttons, ["press"], 12.5, 3, -7)
    assert press == {"schema": "coop.button/1", "seq": 3, "device_time_us": 12_500_000, "clock_offset_us": -7}
    assert button_from_marker(m.buttons, ["release"], 12.6, 4, 0) is None
    assert button_from_marker(m.buttons, [" wheel-left "], 12.6, 4, 0) is not None
    anything = mapping(tmp_path, '[buttons]\nname = "box"\n')
    assert anything.buttons is not None and button_from_marker(anything.buttons, ["7"], 1.0, 0, 0) is not None


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[channels]\nx = 0\ny = 1\n", r"\[stream\] or \[buttons\] missing"),
        ("[stream]\n[channels]\nx = 0\ny = 1\n", r'\[stream\] needs name = "...", type = "..." or source_id = "..."'),
        ('[stream]\ntype = "G"\n[channels]\nx = -1\ny = 1\n', r"\[channels\] x must be a channel label"),
        ('[stream]\ntype = "G"\n[channels]\ny = 1\n', r"\[channels\] x must be a channel label"),
        ('[stream]\ntype = "G"\n[channels]\nx = 0\ny = 1\n[coordinates]\norigin = "centre"\n', r"\[coordinates\] origin must be one of"),
        (
            '[stream]\ntype = "G"\n[channels]\nx = 0\ny = 1\n[coordinates]\nunits = "pixels"\n',
            r"\[coordinates\] width_px must be a number > 0",
        ),
        (
            '[stream]\ntype = "G"\n[channels]\nx = 0\ny = 1\n[surface]\nhomography = [[1, 0], [0, 1]]\n',
            r"\[surface\] homography must be 3 rows",
        ),
        ('[stream]\ntype = "G"\n[eyes]\ncombine = "both"\n', r"\[eyes\] combine must be one of left, right, average, best"),
        (
            '[stream]\ntype = "G"\n[channels]\nx = 0\ny = 1\n[quality]\nmin_confidence = 2\n',
            r"\[quality\] min_confidence must be a number in 0..1",
        ),
        ('[buttons]\ntype = "Markers"\npress = "press"\n', r"\[buttons\] press must be a list of marker strings"),
    ],
)
def test_a_bad_mapping_is_one_line_naming_the_field(tmp_path, text, message) -> None:
    with pytest.raises(ConfigError, match=message) as err:
        mapping(tmp_path, text)
    assert "\n" not in str(err.value)


def test_a_lost_eye_s_missing_value_leaves_the_other_eye_alone(tmp_path) -> None:
    """EyeLink leaves an unrecorded eye at 0 and SMI sends 0 for a lost eye: with ``missing = [0]``
    the average is the seen eye's point, not its mean with (0, 0); both lost: invalid."""
    text = """[stream]\nname = "EyeLink"\n[eyes]\ncombine = "average"\nmissing = [0]
left = { x = 0, y = 1 }\nright = { x = 2, y = 3 }\n[coordinates]\nunits = "pixels"\nwidth_px = 1920\nheight_px = 1080\n"""
    m = mapping(tmp_path, text)
    assert combined_point(m, [960, 540, 0, 0]) == (0.5, 0.5)
    assert combined_point(m, [0, 0, 480, 270]) == (0.25, 0.25)
    assert combined_point(m, [0, 0, 0, 0]) is None
    assert combined_point(m, [960, 540, 480, 270]) == (0.375, 0.375)
    without = mapping(tmp_path, text.replace("missing = [0]\n", ""))
    assert combined_point(without, [960, 540, 0, 0]) == (0.25, 0.25)  # what a mapping without it says
    per_eye = mapping(
        tmp_path, text.replace("missing = [0]\n", "").replace("right = { x = 2, y = 3 }", "right = { x = 2, y = 3, missing = [0] }")
    )
    assert combined_point(per_eye, [960, 540, 0, 0]) == (0.5, 0.5)


def test_a_stream_is_chosen_by_every_property_given() -> None:
    from coop_sim.human.lsl_mapping import StreamRef

    ref = StreamRef(name="iViewX", type=None, source_id="iViewX_10.0.0.2", host="smi-pc")
    assert ref.predicate() == "name='iViewX' and source_id='iViewX_10.0.0.2' and hostname='smi-pc'"
    assert "source_id 'iViewX_10.0.0.2'" in ref.describe()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('[stream]\nname = "a\'b"\n[channels]\nx = 0\ny = 1\n', r"\[stream\] name must be a non-empty string without '"),
        ('[stream]\nname = "T"\n[channels]\nx = 0\ny = 1\n[time]\nstamps = "tracker"\n', r"\[time\] stamps must be one of stream"),
        ('[stream]\nname = "T"\n[channels]\nx = 0\ny = 1\n[time]\ndevice_time_unit = "min"\n', r"\[time\] device_time_unit must be one of"),
        ('[stream]\nname = "T"\n[channels]\nx = 0\ny = 1\n[eyes]\n', None),
        ('[stream]\nname = "T"\n[channels]\nx = 0\ny = 1\nmissing = 0\n', r"\[channels\] missing must be a list of numbers"),
        (
            '[stream]\nname = "T"\n[channels]\nx = 0\ny = 1\n[surface]\nstream = { name = "S" }\nchannels = [0, 1]\n',
            r"\[surface\] channels must list 9",
        ),
    ],
)
def test_new_fields_are_checked(tmp_path, text, message) -> None:
    if message is None:
        mapping(tmp_path, text)
        return
    with pytest.raises(ConfigError, match=message):
        mapping(tmp_path, text)


def test_a_per_frame_surface_stream_maps_each_sample_by_the_latest_homography(tmp_path) -> None:
    from coop_sim.human.lsl_mapping import homography_of

    text = '[stream]\nname = "Neon"\n[channels]\nx = "x"\ny = "y"\n[coordinates]\nunits = "pixels"\nwidth_px = 1600\nheight_px = 1200\n'
    text += '[surface]\nstream = { name = "surface" }\n[display]\npanel = "centre"\n'
    m = resolve(load_mapping(_write(tmp_path, text)), ["x", "y"], (), [f"h{i}" for i in range(9)])
    assert m.surface_channels == tuple(range(9))
    assert combined_point(m, [800, 600]) is None  # no surface seen yet: on no panel
    shifted = homography_of(m, [1.0, 0, -0.25, 0, 1.0, 0, 0, 0, 1.0])  # the head turned: the panel a quarter to the right
    assert combined_point(m, [800, 600], shifted) == (0.25, 0.5)
    assert homography_of(m, [NAN] * 9) is None  # the surface not seen in that frame


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p
