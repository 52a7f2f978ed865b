"""Fixtures of the system tier: one headless Chromium per test module."""

from __future__ import annotations

import pytest

from coop_sim.apps import headless


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = headless.launch(p)
        yield b
        b.close()
