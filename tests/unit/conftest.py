"""The unit tier imports no libsumo, zenoh or browser: checked at the end of a unit-only session."""

from __future__ import annotations

import sys

HEAVY = ("libsumo", "zenoh", "playwright")


def pytest_sessionfinish(session, exitstatus) -> None:
    items = getattr(session, "items", [])
    if not items or any("/unit/" not in str(item.path) for item in items):
        return  # a mixed session: the other tiers load these on purpose
    loaded = [m for m in HEAVY if m in sys.modules]
    if loaded:
        print(f"\nunit tier: {', '.join(loaded)} imported; the unit tests must not need them", file=sys.stderr)
        session.exitstatus = 1
