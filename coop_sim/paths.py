"""Where coop-sim's data files are: scenarios, networks, gaze sessions, Zenoh configs, the HMI page.

They live at the top of the repository (``scenarios/``, ``sumo_nets/``, ``gaze/``, ``services/``,
``studies/``)
and ship inside the package as ``coop_sim/_data/<folder>`` (symbolic links in a checkout, copies
in a wheel), so an installed coop-sim finds them through :mod:`importlib.resources` wherever it
runs. Nothing else in the package builds a path to a data file. What coop-sim makes for the user
(sessions, credentials) goes to the user's own folders (:func:`user_data_dir`,
:func:`user_config_dir`).
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path


def _data(folder: str) -> Path:
    return Path(str(files("coop_sim") / "_data" / folder))


def scenarios_dir() -> Path:
    """The scenario files (``<name>.toml``)."""
    return _data("scenarios")


def nets_dir() -> Path:
    """The SUMO networks, their netconvert sources and ``vtypes.add.xml``."""
    return _data("sumo_nets")


def gaze_dir() -> Path:
    """Recorded gaze sessions (``<scenario>.gaze.jsonl``) and the LSL mapping files."""
    return _data("gaze")


def studies_dir() -> Path:
    """The shipped study files (``<name>.toml``) and their questionnaires (``questionnaires/``)."""
    return _data("studies")


def services_dir() -> Path:
    """The Zenoh configs of the processes (``<role>.json5``) and the HMI page."""
    return _data("services")


def zenoh_config_file(role: str) -> Path:
    return services_dir() / f"{role}.json5"


def zenoh_configs() -> dict[str, Path]:
    """The shipped Zenoh configs by name: ``bridge``, ``lan/bridge``, ... (``services/**/*.json5``),
    the names ``--zenoh-config`` takes besides a file's path."""
    root = services_dir()
    found = sorted(p for p in root.rglob("*.json5") if "node_modules" not in p.parts and p.parent.name != "hmi")
    return {p.relative_to(root).with_suffix("").as_posix(): p for p in found}


def hmi_page_dir() -> Path:
    return services_dir() / "hmi"


def displays_file() -> Path:
    """The driver's display set-ups (``services/displays.toml``)."""
    return services_dir() / "displays.toml"


def _xdg(variable: str, fallback: str) -> Path:
    """A user folder of the XDG base directory spec: ``$VARIABLE`` if set to an absolute path,
    else ``~/<fallback>``."""
    value = os.environ.get(variable, "")
    return Path(value) if os.path.isabs(value) else Path.home() / fallback


def user_data_dir() -> Path:
    """What coop-sim makes for the user, e.g. recorded gaze sessions (``coop-sim make-gaze``):
    ``$XDG_DATA_HOME/coop-sim`` (``~/.local/share/coop-sim``), never inside the package."""
    return _xdg("XDG_DATA_HOME", ".local/share") / "coop-sim"


def user_config_dir() -> Path:
    """The user's coop-sim settings and secrets (the Zenoh credentials):
    ``$XDG_CONFIG_HOME/coop-sim`` (``~/.config/coop-sim``)."""
    return _xdg("XDG_CONFIG_HOME", ".config") / "coop-sim"
