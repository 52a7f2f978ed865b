"""Every dependency is pinned to one version (a resolver's newest is not what the tests ran on:
sumo-data resolved to 1.29 beside SUMO 1.28), and SUMO's packages to one release."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

PROJECT = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]


def requirements() -> list[str]:
    return [*PROJECT["dependencies"], *(r for extra in PROJECT["optional-dependencies"].values() for r in extra)]


def test_every_dependency_is_pinned_to_one_version() -> None:
    # an environment marker may say where a pin applies (labrecorder's wheels: CPython 3.11 and 3.12)
    pinned = r"[A-Za-z0-9_.\-\[\]]+==[0-9][0-9A-Za-z.\-+]*(; python_version < '3\.[0-9]+')?"
    loose = [r for r in requirements() if not re.fullmatch(pinned, r)]
    assert not loose, f"pin these like the rest (name==version): {loose}"


def test_sumos_packages_are_of_one_release() -> None:
    pins = dict(r.split("==") for r in PROJECT["dependencies"])
    sumo = {name: pins[name] for name in ("libsumo", "eclipse-sumo", "sumo-data", "sumolib")}
    assert len(set(sumo.values())) == 1, sumo
