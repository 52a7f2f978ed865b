"""The bridges' link watch (``coop_sim.transport.link_check.LinkWatch``) on a fake bus: it names the problem
once its window has passed without a link, then says when the link comes; linked in time, or
stopped first, it says nothing. Conditions, not wall time: the window is the watch's own timer."""

from __future__ import annotations

import threading

from coop_sim.transport.link_check import LINK_WARNING_S, LinkWatch
from tests.helpers import wait_until


class FakeBus:
    session_name = "lab"

    def __init__(self) -> None:
        self.link = threading.Event()
        self.asked = threading.Event()

    def linked(self) -> bool:
        self.asked.set()
        return self.link.is_set()

    def link_problem(self) -> str:
        return "no Zenoh link: nothing listens there"


def test_the_window_is_within_the_5_s_the_docs_promise() -> None:
    assert 0 < LINK_WARNING_S <= 5.0


def test_no_link_after_the_window_is_named_and_the_link_when_it_comes() -> None:
    bus = FakeBus()
    watch = LinkWatch(bus, lambda line: None, after_s=0.0)  # type: ignore[arg-type]
    try:
        wait_until(lambda: watch.said, 60, "the problem named")
        assert watch.said == ["no Zenoh link: nothing listens there"]
        bus.link.set()
        wait_until(lambda: len(watch.said) == 2, 60, "the link said")
        assert watch.said[1] == "linked to the service of session 'lab'"
    finally:
        watch.stop()


def test_linked_within_the_window_says_nothing() -> None:
    bus = FakeBus()
    bus.link.set()
    watch = LinkWatch(bus, lambda line: None, after_s=0.0)  # type: ignore[arg-type]
    wait_until(bus.asked.is_set, 60, "the watch to look")
    watch.stop()
    assert watch.said == []


def test_stopped_before_the_window_ends_says_nothing() -> None:
    bus = FakeBus()
    watch = LinkWatch(bus, lambda line: None, after_s=3600.0)  # type: ignore[arg-type]
    watch.stop()
    assert not watch._thread.is_alive() and watch.said == [] and not bus.asked.is_set()
