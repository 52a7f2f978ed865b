"""``coop-sim list scenarios|displays|sweeps|studies|planners|configs``: what there is to run, one line each.

Scenarios, display set-ups and studies ship inside the package and are given by name (``coop-sim
run NAME``, ``--display NAME``, ``coop-sim study ... NAME``); studies are listed from the working
directory's ``studies/`` when it has one (a checkout's, or a lab's own), else the package's. Sweep
files are given as files, so they are listed from the working directory's ``sweeps/``. Planners are the registered ones (:mod:`coop_sim.planning.registry`,
chosen with ``--planner NAME`` or ``[planner] name``), each followed by the parameters a run can set
(``--set planner.<param>=value``) with their defaults. Zenoh configs are the shipped ones
(``services/**/*.json5``, :func:`coop_sim.paths.zenoh_configs`), given to ``--zenoh-config`` by
name (``lan/bridge``) from anywhere, a wheel's install too, each with the endpoints it listens on or
connects to.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from coop_sim import toml_text
from coop_sim.contracts.errors import ScenarioError
from coop_sim.paths import displays_file, scenarios_dir, services_dir, studies_dir, zenoh_configs

KINDS = ("scenarios", "displays", "sweeps", "studies", "planners", "configs")
#: A JSON5 config's ``listen``/``connect`` endpoints, as the shipped files write them (one line each).
_ENDPOINTS = re.compile(r"^\s*(listen|connect)\s*:\s*\{\s*endpoints\s*:\s*\[([^\]]*)\]", re.MULTILINE)


def _toml(path: Path) -> dict:
    try:
        return toml_text.parse(path.read_bytes())
    except (OSError, toml_text.TomlError) as exc:
        raise ScenarioError(f"{path}: not a readable TOML file ({exc})") from None


def _describe(path: Path) -> str:
    """A sweep or study file's ``title``, else its first sentence of its leading comment."""
    title = _toml(path).get("title")
    if isinstance(title, str):
        return title
    words: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.removeprefix("#").strip()
        if not line.startswith("#") or not text or text.startswith(("coop-sim ", "python ")):
            break
        words.append(text)
    comment = " ".join(words)
    end = comment.find(". ")
    return comment[: end + 1] if end >= 0 else comment


def _config_line(path: Path) -> str:
    """What a shipped Zenoh config does: the endpoints it listens on and connects to (read from the
    text, without Zenoh: listing loads no adapter)."""
    found = {verb: re.findall(r'"([^"]+)"', items) for verb, items in _ENDPOINTS.findall(path.read_text(encoding="utf-8"))}
    said = [f"{'listens on' if verb == 'listen' else 'connects to'} {', '.join(ends)}" for verb, ends in found.items() if ends]
    return ", ".join(said) or "no endpoints"


def _files(folder: Path, describe: Callable[[Path], str]) -> list[tuple[str, str]]:
    return [(p.stem, describe(p)) for p in sorted(folder.glob("*.toml"))]


def entries(kind: str, cwd: Path) -> tuple[str, list[tuple[str, str]]]:
    """(where they are and how they are given, [(name, description)]) of ``kind``."""
    if kind == "scenarios":
        folder = scenarios_dir()
        return f"scenarios (coop-sim run NAME), in {folder}", _files(folder, lambda p: str(_toml(p).get("description", "")))
    if kind == "displays":
        tables = _toml(displays_file())
        rows = [(name, str(t.get("description", ""))) for name, t in tables.items() if isinstance(t, dict)]
        return f"display set-ups (--display NAME), in {displays_file()}", rows
    if kind == "planners":
        from coop_sim.planning.registry import DEFAULT_PLANNER, entry, planner_names

        rows = []
        for name in planner_names():
            found = entry(name)
            rows.append((name, found.summary + (" (the default)" if name == DEFAULT_PLANNER else "")))
            rows += [(f"  {param}", f"= {json.dumps(default)}") for param, default in found.parameters().items()]
        return "planners (--planner NAME, [planner] name = ...; their parameters: --set planner.PARAM=VALUE)", rows
    if kind == "configs":
        rows = [(name, _config_line(path)) for name, path in zenoh_configs().items()]
        return f"Zenoh configs (--zenoh-config NAME, or a file of your own), in {services_dir()}", rows
    if kind in ("sweeps", "studies"):
        folder = cwd / kind
        if kind == "studies" and not folder.is_dir():
            folder = studies_dir()
        use = "coop-sim sweep sweeps/NAME.toml" if kind == "sweeps" else "coop-sim study ... NAME"
        if not folder.is_dir():
            return f"{kind} ({use}): no {kind}/ folder in {cwd} (the repository's {kind}/: run from a checkout)", []
        return f"{kind} ({use}), in {folder}", _files(folder, _describe)
    raise ValueError(f"coop-sim list {kind!r}: give one of {', '.join(KINDS)}")


def main(kind: str, cwd: Path | None = None) -> int:
    header, rows = entries(kind, cwd or Path.cwd())
    print(header + ":" if rows else header)
    width = max((len(name) for name, _ in rows), default=0)
    for name, description in rows:
        print(f"  {name:<{width}}  {description}".rstrip())
    return 0
