"""The package's build, as pyproject.toml declares it, plus one step: a wheel built from a git
checkout carries the commit it was built from (``coop_sim/_revision.txt``, read by
``coop_sim.revision``), so that runs, reports and figures made with an installed wheel name their
revision. An editable install leaves it out: the checkout's git answers there."""

from __future__ import annotations

import subprocess
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


def checkout_revision() -> str | None:
    """The checkout's commit (``+dirty`` when tracked files differ from it), None without git."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True, check=True, timeout=10)
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=HERE, capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


class BuildWithRevision(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        if (rev := checkout_revision()) is not None:
            target = Path(self.build_lib) / "coop_sim" / "_revision.txt"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(rev + "\n", encoding="utf-8")


setup(cmdclass={"build_py": BuildWithRevision})
