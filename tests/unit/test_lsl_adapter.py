"""The LSL adapter's inlet when the tracker's host stops answering its time correction: pylsl raises
its own TimeoutError (``pylsl.util``, not the builtin), and the inlet refuses the samples with one
warning instead of dying. pylsl's real exception classes, a fake inlet (no stream needed)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from coop_sim.transport import lsl

util = pytest.importorskip("pylsl.util")


class FakeInfo:
    def name(self) -> str:
        return "tracker"


class SilentHost:
    """A stream whose host never answers the time correction, with one sample waiting."""

    def __init__(self, info: object, max_buflen: int, processing_flags: int = 0) -> None: ...

    def info(self, timeout: float) -> FakeInfo:
        return FakeInfo()

    def time_correction(self, timeout: float) -> float:
        raise util.TimeoutError("the operation failed due to a timeout")

    def pull_chunk(self, timeout: float) -> tuple[list[list[float]], list[float]]:
        return [[0.5, 0.5]], [12.0]


def test_an_inlet_whose_host_does_not_answer_refuses_its_samples_and_warns_once(monkeypatch) -> None:
    monkeypatch.setattr(
        lsl, "_lib", SimpleNamespace(StreamInlet=SilentHost, util=util, proc_none=0, proc_clocksync=1, proc_dejitter=2, proc_monotonize=4)
    )
    warnings: list[str] = []
    inlet = lsl.Inlet(object(), warnings.append)
    assert inlet.pull(now=0.0) == [] and inlet.pull(now=3.0) == []
    assert inlet.refused == 2 and inlet.tc is None
    assert len(warnings) == 1 and "no time correction from stream 'tracker' (TimeoutError)" in warnings[0]


def test_a_time_that_is_not_one_is_none() -> None:
    from coop_sim.bridges.lsl import MAX_TIME_S, micros

    assert micros(1.5) == 1_500_000 and micros(-2) == -2_000_000 and micros("3.25") == 3_250_000
    for bad in (float("nan"), float("inf"), -float("inf"), 1e300, MAX_TIME_S, "nan", "x", None, [1.0]):
        assert micros(bad) is None, bad
