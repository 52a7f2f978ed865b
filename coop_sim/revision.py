"""The revision of the code this process runs: the one the wheel was built from
(``coop_sim/_revision.txt``, written by ``setup.py`` when it builds the package from a git checkout),
else the checkout's (``git rev-parse``), else ``"unknown"``. Runs record it (``git_revision``), and
the report and its figures name it, so a result from an installed wheel still says what made it."""

from __future__ import annotations

import functools
import subprocess
from importlib import resources
from pathlib import Path

#: The file the build writes into the package (never in the checkout: there git answers).
BUILD_FILE = "_revision.txt"


def built_revision() -> str | None:
    """The revision the installed package was built from (None: not built with one, e.g. a checkout)."""
    try:
        text = resources.files("coop_sim").joinpath(BUILD_FILE).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None
    return text or None


@functools.cache  # a process's code does not change, and each ask is a git process (benchmarks/bench_startup.py)
def _asked_git() -> str:
    out = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5, check=True
    )
    return out.stdout.strip()


def revision() -> str:
    """The build's revision, else the checkout's; "unknown" is not kept (asked again)."""
    if (built := built_revision()) is not None:
        return built
    try:
        return _asked_git()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
