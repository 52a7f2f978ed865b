"""The Lab Streaming Layer adapter: the only module of coop-sim that imports pylsl.

pylsl is the optional ``[lsl]`` extra, imported when a stream is first opened: without it every
function here raises :class:`MissingPylsl` with the install line, never a ModuleNotFoundError
traceback. Two sides use it: the LSL bridge reads a tracker's streams (:class:`Inlet`, with its
time correction and channel labels), the study's service and console write and read coop-sim's own
streams (:func:`outlet`, :class:`LiveInlet`). Time stamps are seconds on this machine's LSL clock
(:func:`local_clock`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

from coop_sim.contracts.errors import ConfigError

INSTALL = "pip install 'coop-sim[lsl]'"
#: Sample formats by name (pylsl's channel formats).
FORMATS = ("string", "double64", "float32")


class MissingPylsl(ConfigError):
    """pylsl is not installed (the ``[lsl]`` extra)."""


_lib: ModuleType | None = None


def pylsl() -> ModuleType:
    """The pylsl module, imported once (:class:`MissingPylsl` if it is not installed)."""
    global _lib
    if _lib is None:
        try:
            import pylsl as lib
        except ImportError:
            raise MissingPylsl(f"pylsl is not installed: {INSTALL}") from None
        _lib = lib
    return _lib


def local_clock() -> float:
    return float(pylsl().local_clock())


#: How an inlet's time stamps are taken (``[time] stamps`` of a mapping).
STAMPS = ("stream", "estimated", "receipt")


class Inlet:
    """One stream's inlet. ``stamps="stream"``: the sender stamps on its LSL clock, and liblsl
    itself maps the stamps to this machine's clock (pylsl's ``processing_flags``: clock sync;
    with ``dejitter`` also dejitter and monotonize, for a tracker that stamps every sample at its
    nominal rate: one non-finite stamp makes every later one NaN or infinite, and a sender whose
    real rate is off the nominal one gets stamps tens of ms off); its time correction is asked
    every 2 s only to know that the sender's host answers (samples are refused while it does
    not: a stamp off by an unknown offset is worse than none). ``estimated``: the stamps are
    the tracker's own clock, passed on as they are (the caller estimates their offset).
    ``receipt``: each sample stamped with this machine's LSL clock when it is pulled."""

    def __init__(self, info: Any, warn: Callable[[str], None], stamps: str = "stream", dejitter: bool = False) -> None:
        if stamps not in STAMPS:
            raise ValueError(f"stamps {stamps!r}: one of {STAMPS}")
        lib = pylsl()
        # pylsl's own TimeoutError and LostError (pylsl.util; not the builtin TimeoutError)
        self._unanswered = (TimeoutError, lib.util.TimeoutError, lib.util.LostError)
        self.stamps = stamps
        flags = lib.proc_none
        if stamps == "stream":
            flags = lib.proc_clocksync | (lib.proc_dejitter | lib.proc_monotonize if dejitter else 0)
        self.inlet = lib.StreamInlet(info, max_buflen=5, processing_flags=flags)
        self.info = self.inlet.info(timeout=5.0)  # the full description (a resolved info has none)
        self.name = self.info.name()
        self.warn = warn
        self.tc: float | None = None
        self._next_tc = 0.0
        self.refused = 0

    def describe(self) -> str:
        return f"{self.name!r} ({self.info.type()}, {self.info.channel_count()} channels)"

    def labels(self) -> list[str | None]:
        """The channels' labels as the stream's description lists them (None: unlabelled)."""
        out: list[str | None] = []
        c = self.info.desc().child("channels").child("channel")
        while not c.empty():
            out.append(c.child_value("label") or None)
            c = c.next_sibling("channel")
        n = self.info.channel_count()
        return (out + [None] * n)[:n]

    def pull(self, now: float) -> list[tuple[list[Any], float]]:
        """New samples and their times (s): on this machine's LSL clock (``stream``, refused while
        the sender's host does not answer; ``receipt``), or the tracker's own (``estimated``)."""
        if self.stamps != "stream":
            samples, stamps = self.inlet.pull_chunk(timeout=0.01)
            if self.stamps == "receipt":
                t = local_clock()
                return [(s, t) for s in samples]
            return list(zip(samples, stamps, strict=True))
        if now >= self._next_tc:
            self._next_tc = now + 2.0
            try:
                self.tc = self.inlet.time_correction(timeout=1.0)
            except self._unanswered as exc:
                if self.tc is not None or self.refused == 0:
                    self.warn(
                        f"no time correction from stream {self.name!r} ({type(exc).__name__}): its samples are refused until it answers"
                    )
                self.tc = None
        samples, stamps = self.inlet.pull_chunk(timeout=0.01)
        if self.tc is None:
            self.refused += len(samples)
            return []
        return list(zip(samples, stamps, strict=True))  # already on this machine's clock (clock sync)


def find(predicate: str, what: str, timeout_s: float, warn: Callable[[str], None], stamps: str = "stream", dejitter: bool = False) -> Inlet:
    """The first stream matching the XPath ``predicate`` (``name='X' and source_id='Y'``; ``what``
    says it in words) within ``timeout_s``; when none does, the error lists the streams that are
    on the network, so a name or type that is nearly right is seen at once."""
    lib = pylsl()
    found = lib.resolve_bypred(predicate, 1, timeout_s)
    if not found:
        seen = [f"{i.name()!r} (type {i.type()!r}, source_id {i.source_id()!r}, host {i.hostname()!r})" for i in lib.resolve_streams(1.0)]
        raise ConfigError(f"no LSL stream with {what} within {timeout_s:g} s; streams seen: {'; '.join(seen) or 'none'}")
    return Inlet(found[0], warn, stamps, dejitter)


class LiveInlet:
    """A stream found by a predicate (XPath, e.g. ``name='X' and source_id='Y'``), looked for
    without blocking (a short look at most every ``retry_s``) and read without waiting. The inlet
    recovers by itself when the stream is made anew under the same source id."""

    def __init__(self, predicate: str, retry_s: float = 2.0, max_buffer_s: int = 60) -> None:
        pylsl()  # missing: refused here, when the program starts, not at its first look
        self.predicate, self.retry_s, self.max_buffer_s = predicate, retry_s, max_buffer_s
        self.inlet: Any = None
        self._next_look = 0.0

    def pull(self) -> list[list[Any]]:
        """The samples that arrived since the last call ([] while the stream is not found)."""
        lib = pylsl()
        if self.inlet is None:
            if lib.local_clock() < self._next_look:
                return []
            self._next_look = lib.local_clock() + self.retry_s
            found = lib.resolve_bypred(self.predicate, 1, 0.05)
            if not found:
                return []
            self.inlet = lib.StreamInlet(found[0], max_buflen=self.max_buffer_s)
        chunk, _ = self.inlet.pull_chunk(timeout=0.0)
        return list(chunk)


class Outlet:
    """A stream this process publishes: ``push(values, stamp_s)`` with a stamp on the LSL clock."""

    def __init__(self, outlet: Any) -> None:
        self._outlet = outlet

    def push(self, values: Sequence[Any], stamp_s: float) -> None:
        self._outlet.push_sample(list(values), stamp_s)

    def has_consumers(self) -> bool:
        """Whether an inlet (a recorder) is connected to the stream now."""
        return bool(self._outlet.have_consumers())

    def wait_for_consumers(self, timeout_s: float) -> bool:
        """Whether an inlet (a recorder) is connected to the stream within ``timeout_s``."""
        return bool(self._outlet.wait_for_consumers(max(0.0, timeout_s)))


def outlet(
    name: str,
    kind: str,
    channels: Sequence[tuple[str, str]],
    rate_hz: float | None,
    fmt: str,
    source_id: str,
    *,
    can_drop_samples: bool = False,
) -> Outlet:
    """A stream ``name`` of type ``kind`` with labelled channels (label, unit), ``rate_hz`` samples a
    second (None: irregular, as markers are), sample format ``fmt`` (:data:`FORMATS`) and a
    ``source_id`` under which a recorder recognises it when it is made anew. ``can_drop_samples``:
    the stream's samples may pause (the XDF meta-data's ``synchronization/can_drop_samples``), so a
    reader keeps their stamps as measured instead of fitting a line through them (pyxdf's dejitter,
    which would run one line across the pauses)."""
    if fmt not in FORMATS:
        raise ValueError(f"LSL sample format {fmt!r}: one of {FORMATS}")
    lib = pylsl()
    formats = {"string": lib.cf_string, "double64": lib.cf_double64, "float32": lib.cf_float32}
    rate = lib.IRREGULAR_RATE if rate_hz is None else rate_hz
    info = lib.StreamInfo(name, kind, len(channels), rate, formats[fmt], source_id)
    desc = info.desc().append_child("channels")
    for label, unit in channels:
        ch = desc.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
    if can_drop_samples:
        info.desc().append_child("synchronization").append_child_value("can_drop_samples", "true")
    return Outlet(lib.StreamOutlet(info))
