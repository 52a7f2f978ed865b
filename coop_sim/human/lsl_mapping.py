"""The LSL bridge's mapping files (``gaze/lsl/*.toml``): which streams, which channel is what, and
one LSL sample -> a ``coop.gaze/1`` message, one marker -> a ``coop.button/1`` press.

Pure Python (the pylsl process is :mod:`coop_sim.bridges.lsl`). A mapping names a gaze stream
(``[stream]``), a marker stream of buttons (``[buttons]``), or both. A channel is given by its
label (a string: the ``<channels><channel><label>`` of the stream's description) or its index (a
whole number); :func:`resolve` turns labels into indices once the stream is found.

A stream is chosen by every property ``[stream]`` gives (name, type, source_id, host). Time
stamps: ``[time]`` (:data:`STAMPS`). One gaze sample becomes a point on one panel of the display set-up:

1. the point: ``[channels] x, y`` or, for two eyes, ``[eyes]`` (``combine`` = ``left``,
   ``right``, ``average`` of the valid eyes, or ``best``: the valid eye of the higher confidence);
2. ``[coordinates]``: ``units`` (``normalised`` 0..1, or ``pixels`` of a ``width_px`` x
   ``height_px`` frame), ``origin`` (``top-left``, or ``bottom-left``: y grows upwards) and
   ``flip_x``, giving normalised coordinates with the origin top left;
3. ``[surface]`` (optional): a 3x3 ``homography`` from those coordinates (a scene camera's frame)
   to the surface's (normalised, origin top left), as a surface tracker gives it;
4. the panel: a ``panel`` channel (its index in the set-up) or ``[display] panel`` (name or index).

Validity: an eye (or the one point) is valid when its coordinates are finite and, after step 3,
within 0..1; when its ``valid`` channel, if any, is above 0.5; and when its ``confidence``, if any,
is at least ``[quality] min_confidence``; an eye whose x or y is one of its ``missing`` values is lost.
A layout without a ``valid`` channel (invalid samples
as NaN, or out-of-range points) needs none.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from coop_sim import toml_text
from coop_sim.contracts.errors import ConfigError
from coop_sim.contracts.wire import BUTTON_SCHEMA, GAZE_SCHEMA
from coop_sim.human.display import Display

Channel = int | str
"""A channel by index (0, 1, ...) or by label."""
COMBINE = ("left", "right", "average", "best")
ORIGINS = ("top-left", "bottom-left")
#: ``[time] stamps``: how a sample's time is known (see :class:`LslMapping.stamps`).
STAMPS = ("stream", "estimated", "receipt")
#: ``[time] device_time_unit`` -> seconds per unit.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}


@dataclass(frozen=True, slots=True, kw_only=True)
class EyeChannels:
    x: Channel
    y: Channel
    valid: Channel | None = None
    confidence: Channel | None = None
    missing: tuple[float, ...] = ()
    """Raw values of x or y that mean the eye is lost (EyeLink's and SMI's 0), before any scaling."""


@dataclass(frozen=True, slots=True, kw_only=True)
class StreamRef:
    name: str | None
    type: str | None
    source_id: str | None = None
    host: str | None = None
    """The stream's ``hostname`` (the PC that streams it)."""

    def predicate(self) -> str:
        """The XPath predicate every given property must match (LSL's ``resolve_bypred``)."""
        given = {"name": self.name, "type": self.type, "source_id": self.source_id, "hostname": self.host}
        return " and ".join(f"{k}='{v}'" for k, v in given.items() if v)

    def describe(self) -> str:
        return ", ".join(f"{k} {v!r}" for k, v in (("name", self.name), ("type", self.type), ("source_id", self.source_id),
                                                    ("host", self.host)) if v)  # fmt: skip


@dataclass(frozen=True, slots=True, kw_only=True)
class Buttons:
    """A marker stream whose markers are button presses (a button box, a wheel's buttons)."""

    stream: StreamRef
    press: tuple[str, ...]
    """Markers that are presses (empty: every marker)."""
    channel: Channel = 0

    def is_press(self, marker: str) -> bool:
        return not self.press or marker.strip() in self.press


@dataclass(frozen=True, slots=True, kw_only=True)
class LslMapping:
    source: str
    """The file (for messages)."""
    stream: StreamRef | None
    eyes: tuple[EyeChannels, ...]
    """One point (``[channels] x, y``) or two eyes, left first."""
    combine: str
    panel: Channel | None
    panel_index: int | str
    """The panel (index or name) when no panel channel."""
    valid: Channel | None
    confidence: Channel | None
    device_time: Channel | None
    device_time_s: float
    """Seconds per unit of the ``device_time`` channel (``[time] device_time_unit``)."""
    stamps: str
    """``stream``: the LSL time stamps are on the sender's LSL clock (pylsl's clock sync, dejitter
    and monotonize correct them); ``estimated``: they are on the tracker's own clock (the Tobii Pro
    App's, Tobii Stream Engine's), its offset estimated from the arrivals; ``receipt``: the time
    the bridge pulled the sample. A ``device_time`` channel overrides all three."""
    dejitter: bool
    """``[time] dejitter``: liblsl's dejitter and monotonize on ``stream`` stamps."""
    min_confidence: float
    pixels: tuple[float, float] | None
    """``units = "pixels"``: the frame's width and height; None: normalised."""
    bottom_left: bool
    flip_x: bool
    homography: tuple[tuple[float, ...], ...] | None
    surface_stream: StreamRef | None = None
    """A stream of per-frame homographies (a head-mounted camera's surface tracker), 9 channels
    row-major in ``surface_channels``; the latest one maps each gaze sample (no static homography)."""
    surface_channels: tuple[Channel, ...] = ()
    buttons: Buttons | None

    def channels(self) -> list[Channel]:
        """Every channel of the gaze stream the mapping reads."""
        out: list[Channel | None] = [self.panel, self.valid, self.confidence, self.device_time]
        for e in self.eyes:
            out += [e.x, e.y, e.valid, e.confidence]
        return [c for c in out if c is not None]

    @property
    def channels_needed(self) -> int:
        """Channels the stream must have (with every channel an index)."""
        return 1 + max((c for c in self.channels() if isinstance(c, int)), default=-1)


def load_mapping(path: Path) -> LslMapping:
    """The mapping file at ``path``, checked (a bad one: :class:`ConfigError` naming the field)."""
    try:
        t = toml_text.parse(Path(path).read_bytes())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such LSL mapping file (see the examples in gaze/lsl/)") from None
    except (OSError, toml_text.TomlError) as exc:
        raise ConfigError(f"{path}: not a TOML mapping file ({exc})") from None
    return _Reader(str(path), t).mapping()


class _Reader:
    def __init__(self, source: str, t: dict[str, Any]) -> None:
        self.source, self.t = source, t

    def fail(self, field: str, what: str) -> ConfigError:
        return ConfigError(f"{self.source}: {field} {what}")

    def table(self, name: str) -> dict[str, Any]:
        v = self.t.get(name, {})
        if not isinstance(v, dict):
            raise self.fail(f"[{name}]", "must be a table")
        return v

    def channel(self, where: str, table: dict[str, Any], key: str, required: bool) -> Channel | None:
        v = table.get(key)
        if v is None and not required:
            return None
        if isinstance(v, str) and v:
            return v
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise self.fail(f"{where} {key}", f'must be a channel label ("x") or index (0, 1, ...), got {v!r}')
        return v

    def stream_ref(self, where: str, table: dict[str, Any]) -> StreamRef:
        got: dict[str, str | None] = {}
        for key in ("name", "type", "source_id", "host"):
            v = table.get(key)
            if v is not None and (not isinstance(v, str) or not v or "'" in v):
                raise self.fail(f"{where} {key}", f"must be a non-empty string without ' (the stream's {key}), got {v!r}")
            got[key] = v
        if not got["name"] and not got["type"] and not got["source_id"]:
            raise self.fail(where, 'needs name = "...", type = "..." or source_id = "..." of the LSL stream (host optional)')
        return StreamRef(name=got["name"], type=got["type"], source_id=got["source_id"], host=got["host"])

    def missing(self, where: str, table: dict[str, Any], default: tuple[float, ...] = ()) -> tuple[float, ...]:
        v = table.get("missing")
        if v is None:
            return default
        if not isinstance(v, list) or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
            raise self.fail(f"{where} missing", f"must be a list of numbers that mean a lost eye (e.g. [0]), got {v!r}")
        return tuple(float(x) for x in v)

    def mapping(self) -> LslMapping:
        stream = self.stream_ref("[stream]", self.table("stream")) if "stream" in self.t else None
        buttons = self.buttons()
        if stream is None and buttons is None:
            raise self.fail("[stream] or [buttons]", "missing: a mapping names a gaze stream, a marker stream of buttons, or both")
        ch, coords, quality = self.table("channels"), self.table("coordinates"), self.table("quality")
        eyes, combine = self.eyes(ch) if stream is not None else ((), "left")
        units, origin = coords.get("units", "normalised"), coords.get("origin", "top-left")
        if units not in ("normalised", "pixels"):
            raise self.fail("[coordinates] units", f'must be "normalised" or "pixels", got {units!r}')
        if origin not in ORIGINS:
            raise self.fail("[coordinates] origin", f"must be one of {', '.join(ORIGINS)}, got {origin!r}")
        pixels = (self.positive(coords, "width_px"), self.positive(coords, "height_px")) if units == "pixels" else None
        panel_index = self.table("display").get("panel", 0)
        if isinstance(panel_index, bool) or not isinstance(panel_index, int | str):
            raise self.fail("[display] panel", f"must be a panel's name or index, got {panel_index!r}")
        min_conf = quality.get("min_confidence", 0.0)
        if isinstance(min_conf, bool) or not isinstance(min_conf, int | float) or not 0 <= min_conf <= 1:
            raise self.fail("[quality] min_confidence", f"must be a number in 0..1, got {min_conf!r}")
        stamps, unit_s, dejitter = self.time()
        surface_stream, surface_channels = self.surface_stream()
        return LslMapping(
            source=self.source, stream=stream, eyes=eyes, combine=combine, panel=self.channel("[channels]", ch, "panel", False),
            panel_index=panel_index, valid=self.channel("[channels]", ch, "valid", False),
            confidence=self.channel("[channels]", ch, "confidence", False), device_time=self.channel("[channels]", ch, "device_time", False),
            device_time_s=unit_s, stamps=stamps, dejitter=dejitter,
            min_confidence=float(min_conf), pixels=pixels, bottom_left=origin == "bottom-left", flip_x=bool(coords.get("flip_x", False)),
            homography=self.homography(), surface_stream=surface_stream, surface_channels=surface_channels, buttons=buttons,
        )  # fmt: skip

    def positive(self, table: dict[str, Any], key: str) -> float:
        v = table.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise self.fail(f"[coordinates] {key}", f'must be a number > 0 with units = "pixels", got {v!r}')
        return float(v)

    def eyes(self, ch: dict[str, Any]) -> tuple[tuple[EyeChannels, ...], str]:
        eyes = self.table("eyes")
        if not eyes:
            x, y = self.channel("[channels]", ch, "x", True), self.channel("[channels]", ch, "y", True)
            return (EyeChannels(x=x, y=y, missing=self.missing("[channels]", ch)),), "left"  # type: ignore[arg-type]
        combine = eyes.get("combine", "average")
        if combine not in COMBINE:
            raise self.fail("[eyes] combine", f"must be one of {', '.join(COMBINE)}, got {combine!r}")
        out = []
        shared = self.missing("[eyes]", eyes)
        for side in ("left", "right"):
            e = eyes.get(side)
            if not isinstance(e, dict):
                raise self.fail(f"[eyes] {side}", "must be a table { x = ..., y = ... } (valid, confidence optional)")
            where = f"[eyes] {side}"
            x, y = self.channel(where, e, "x", True), self.channel(where, e, "y", True)
            conf = self.channel(where, e, "confidence", False)
            if combine == "best" and conf is None:
                raise self.fail(f"{where} confidence", 'is needed with combine = "best" (the better eye by confidence)')
            out.append(
                EyeChannels(x=x, y=y, valid=self.channel(where, e, "valid", False), confidence=conf, missing=self.missing(where, e, shared))  # type: ignore[arg-type]
            )
        return tuple(out), combine

    def time(self) -> tuple[str, float, bool]:
        t = self.table("time")
        dejitter = t.get("dejitter", False)
        if not isinstance(dejitter, bool):
            raise self.fail("[time] dejitter", f"must be true or false, got {dejitter!r}")
        stamps, unit = t.get("stamps", "stream"), t.get("device_time_unit", "s")
        if stamps not in STAMPS:
            raise self.fail("[time] stamps", f"must be one of {', '.join(STAMPS)}, got {stamps!r}")
        if unit not in TIME_UNITS:
            raise self.fail("[time] device_time_unit", f"must be one of {', '.join(TIME_UNITS)}, got {unit!r}")
        if dejitter and stamps != "stream":
            raise self.fail("[time] dejitter", 'applies to stamps = "stream" only')
        return stamps, TIME_UNITS[unit], dejitter

    def surface_stream(self) -> tuple[StreamRef | None, tuple[Channel, ...]]:
        sf = self.table("surface")
        if "stream" not in sf:
            return None, ()
        if "homography" in sf:
            raise self.fail("[surface]", "takes homography (a fixed one) or stream (one per frame), not both")
        ref = sf["stream"]
        if not isinstance(ref, dict):
            raise self.fail("[surface] stream", 'must be a table { name = "..." } of the homography stream')
        chans = sf.get("channels", list(range(9)))
        if not isinstance(chans, list) or len(chans) != 9:
            raise self.fail("[surface] channels", f"must list 9 channels (the homography row by row), got {chans!r}")
        table = {str(i): c for i, c in enumerate(chans)}
        return self.stream_ref("[surface] stream", ref), tuple(self.channel("[surface] channels", table, str(i), True) for i in range(9))  # type: ignore[misc]

    def homography(self) -> tuple[tuple[float, ...], ...] | None:
        h = self.table("surface").get("homography")
        if h is None:
            return None
        ok = isinstance(h, list) and len(h) == 3 and all(isinstance(r, list) and len(r) == 3 for r in h)
        if not ok or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for r in h for v in r):
            raise self.fail("[surface] homography", "must be 3 rows of 3 finite numbers")
        return tuple(tuple(float(v) for v in r) for r in h)

    def buttons(self) -> Buttons | None:
        if "buttons" not in self.t:
            return None
        b = self.table("buttons")
        press = b.get("press", [])
        if not isinstance(press, list) or not all(isinstance(p, str) for p in press):
            raise self.fail("[buttons] press", f'must be a list of marker strings (["press"]; empty: every marker), got {press!r}')
        channel = self.channel("[buttons]", b, "channel", False)
        return Buttons(
            stream=self.stream_ref("[buttons]", b), press=tuple(p.strip() for p in press), channel=0 if channel is None else channel
        )


def resolve(
    m: LslMapping, labels: Sequence[str | None], buttons_labels: Sequence[str | None] = (), surface_labels: Sequence[str | None] = ()
) -> LslMapping:
    """``m`` with every channel label replaced by its index in ``labels`` (the gaze stream's) and
    ``buttons_labels`` (the marker stream's); a label the stream does not have, or an index beyond
    its channels, is a :class:`ConfigError` that lists the stream's labels."""

    def index(c: Channel | None, names: Sequence[str | None], what: str) -> int | None:
        if c is None:
            return None
        if isinstance(c, int):
            if c >= len(names):
                raise ConfigError(f"{m.source}: channel {c} of the {what} stream does not exist (it has {len(names)} channels)")
            return c
        if c not in names:
            known = ", ".join(repr(n) for n in names if n) or "none"
            raise ConfigError(f"{m.source}: the {what} stream has no channel labelled {c!r} (its labels: {known})")
        return names.index(c)

    def eye(e: EyeChannels) -> EyeChannels:
        return EyeChannels(
            x=index(e.x, labels, "gaze"),  # type: ignore[arg-type]
            y=index(e.y, labels, "gaze"),  # type: ignore[arg-type]
            valid=index(e.valid, labels, "gaze"),
            confidence=index(e.confidence, labels, "gaze"),
            missing=e.missing,
        )

    out = m
    if m.stream is not None and labels:
        out = replace(
            m, eyes=tuple(eye(e) for e in m.eyes), panel=index(m.panel, labels, "gaze"), valid=index(m.valid, labels, "gaze"),
            confidence=index(m.confidence, labels, "gaze"), device_time=index(m.device_time, labels, "gaze"),
        )  # fmt: skip
    if m.buttons is not None and buttons_labels:
        b = replace(m.buttons, channel=index(m.buttons.channel, buttons_labels, "marker") or 0)
        out = replace(out, buttons=b)
    if m.surface_stream is not None and surface_labels:
        out = replace(out, surface_channels=tuple(index(c, surface_labels, "surface") for c in m.surface_channels))  # type: ignore[misc]
    return out


def _value(sample: Sequence[Any], c: Channel | None) -> float | None:
    if c is None:
        return None
    try:
        return float(sample[c])  # type: ignore[index]
    except (TypeError, ValueError, IndexError):
        return math.nan


Homography = tuple[tuple[float, ...], ...]


def homography_of(m: LslMapping, sample: Sequence[Any]) -> Homography | None:
    """One sample of the surface stream as a homography (None: not 9 finite numbers, e.g. the
    surface not seen in that frame)."""
    v = [_value(sample, c) for c in m.surface_channels]
    if len(v) != 9 or not all(x is not None and math.isfinite(x) for x in v):
        return None
    return tuple(tuple(v[3 * r : 3 * r + 3]) for r in range(3))  # type: ignore[arg-type, misc]


def _point(m: LslMapping, x: float, y: float, h: Homography | None = None) -> tuple[float, float] | None:
    """Steps 2-3: the point on the surface, normalised with the origin top left (None: not finite).
    ``h``: the frame's homography (a surface stream's), else the mapping's fixed one."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return None
    if m.pixels is not None:
        x, y = x / m.pixels[0], y / m.pixels[1]
    if m.bottom_left:
        y = 1.0 - y
    if m.flip_x:
        x = 1.0 - x
    if m.surface_stream is not None and h is None:
        return None  # no surface seen yet (or in this frame): the point is on no panel
    if (h := h or m.homography) is not None:
        (a, b, c), (d, e, f), (g, h_, i) = h
        w = g * x + h_ * y + i
        if not (math.isfinite(w) and abs(w) > 1e-12):
            return None
        x, y = (a * x + b * y + c) / w, (d * x + e * y + f) / w
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None


def normalised(m: LslMapping, x: float, y: float) -> tuple[float, float] | None:
    """Step 2 alone: a tracker's point as the mapping's ``[coordinates]`` read it, normalised with
    the origin top left, before any homography (what ``[surface] homography`` takes)."""
    return _point(replace(m, homography=None, surface_stream=None), x, y)


def _eye(m: LslMapping, sample: Sequence[Any], e: EyeChannels, h: Homography | None) -> tuple[tuple[float, float], float | None] | None:
    """One eye's point and confidence, or None when it is not valid (lost: a ``missing`` value)."""
    x, y = _value(sample, e.x), _value(sample, e.y)
    if x in e.missing or y in e.missing:
        return None
    p = _point(m, x, y, h) if x is not None and y is not None else None
    if p is None or not (0 <= p[0] <= 1 and 0 <= p[1] <= 1):
        return None
    v = _value(sample, e.valid)
    if v is not None and not v > 0.5:
        return None
    conf = _value(sample, e.confidence)
    if conf is not None and not conf >= m.min_confidence:
        return None
    return p, conf


def combined_point(m: LslMapping, sample: Sequence[Any], h: Homography | None = None) -> tuple[float, float] | None:
    """The sample's gaze point (normalised on the surface, origin top left), or None when invalid
    (``h``: the frame's homography from the surface stream)."""
    v, conf = _value(sample, m.valid), _value(sample, m.confidence)
    if (v is not None and not v > 0.5) or (conf is not None and not conf >= m.min_confidence):
        return None
    eyes = [_eye(m, sample, e, h) for e in m.eyes]
    if len(eyes) == 1 or m.combine == "left":
        return eyes[0][0] if eyes[0] else None
    if m.combine == "right":
        return eyes[1][0] if eyes[1] else None
    valid = [e for e in eyes if e is not None]
    if not valid:
        return None
    if m.combine == "best":
        return max(valid, key=lambda e: e[1] or 0.0)[0]  # left first: a tie keeps the left eye
    return (sum(p[0] for p, _ in valid) / len(valid), sum(p[1] for p, _ in valid) / len(valid))


def panel_of(m: LslMapping, sample: Sequence[Any], display: Display) -> int | None:
    """The index of the sample's panel in ``display`` (None: no such panel)."""
    if m.panel is not None:
        k = _value(sample, m.panel)
        if k is None or not math.isfinite(k):
            return None
        i = round(k)
    elif isinstance(m.panel_index, str):
        names = [p.name for p in display.panels]
        if m.panel_index not in names:
            return None
        i = names.index(m.panel_index)
    else:
        i = m.panel_index
    return i if 0 <= i < len(display.panels) else None


def gaze_from_sample(
    m: LslMapping, sample: Sequence[Any], device_time_s: float, seq: int, display: Display, offset_us: int, h: Homography | None = None
) -> dict[str, Any] | None:
    """The gaze message of one sample (None: a sample that cannot be one, e.g. no such panel);
    ``h``: the latest homography of the surface stream."""
    k = panel_of(m, sample, display)
    if k is None:
        return None
    p = display.panels[k]
    point = combined_point(m, sample, h)
    conf = _value(sample, m.confidence)
    return {
        "schema": GAZE_SCHEMA, "seq": seq, "device_time_us": max(0, round(device_time_s * 1e6)), "panel": p.name,
        "x_px": round(point[0] * p.width_px, 2) if point else 0.0, "y_px": round(point[1] * p.height_px, 2) if point else 0.0,
        "valid": point is not None, "confidence": conf if conf is not None and math.isfinite(conf) else None,
        "source": "lsl", "clock_offset_us": offset_us,
    }  # fmt: skip


def button_from_marker(b: Buttons, sample: Sequence[Any], device_time_s: float, seq: int, offset_us: int) -> dict[str, Any] | None:
    """The press of one marker sample (None: a marker that is not a press)."""
    c = b.channel if isinstance(b.channel, int) else 0
    marker = str(sample[c]) if c < len(sample) else ""
    if not b.is_press(marker):
        return None
    return {"schema": BUTTON_SCHEMA, "seq": seq, "device_time_us": max(0, round(device_time_s * 1e6)), "clock_offset_us": offset_us}
