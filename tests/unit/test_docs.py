"""The docs name what exists: modules and folders, make targets, commands, files and code names.

Each test reads the Markdown of the repository (README.md, docs/*.md and the data folders'
READMEs) and checks what it names against the code, so a rename that forgets a doc fails here.
"""

from __future__ import annotations

import argparse
import ast
import re
from functools import cache
from pathlib import Path

import pytest

from tests.helpers import parsed
from tests.unit.test_architecture import LAYERS

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "coop_sim"
DOCS = sorted(  # the project's docs, never a tool's (``.pytest_cache/README.md``) or a build's
    p
    for p in [ROOT / "README.md", *ROOT.glob("docs/*.md"), *ROOT.glob("*/README.md"), *ROOT.glob("gaze/*/README.md")]
    if p.is_file() and not any(part.startswith(".") or part in ("build", "node_modules") for part in p.relative_to(ROOT).parts)
)
#: Top-level folders whose paths the docs name (``services/cosim.json5``, ``gaze/lsl/``, ...).
TOP_FOLDERS = ("services", "scenarios", "gaze", "coop_sim", "sweeps", "studies", "sumo_nets", "benchmarks", "tests", "docs")


def rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def code_of(text: str) -> list[str]:
    """The fenced blocks and the inline code spans of a Markdown text."""
    blocks = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.S | re.M)
    prose = re.sub(r"^```[^\n]*\n.*?^```", "", text, flags=re.S | re.M)
    return blocks + re.findall(r"`([^`\n]+)`", prose)


def layer_table() -> dict[str, str]:
    """ARCHITECTURE.md's layer table: folder (``world/``; ``coop_sim/`` for the top) -> its modules cell."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    section = text.split("\n## Layers\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].isdigit():
            rows[cells[1].strip("`")] = cells[2]
    return rows


def test_layer_table_names_every_folder_in_layer_order() -> None:
    rows = layer_table()
    assert list(rows) == ["coop_sim/", *[f"{layer}/" for layer in LAYERS]], "docs/ARCHITECTURE.md: the layer table's folders"


def test_layer_table_names_every_module_and_only_modules_that_exist() -> None:
    problems = []
    for folder, cell in layer_table().items():
        base = PACKAGE if folder == "coop_sim/" else PACKAGE / folder
        named = set(re.findall(r"`([\w/]+(?:\.\w+)?/?)`", cell))
        files = {p.name for p in base.glob("*.py") if p.name != "__init__.py"}
        subfolders = {f"{p.name}/" for p in base.iterdir() if p.is_dir() and p.name != "__pycache__"}
        if folder == "coop_sim/":
            subfolders -= {f"{layer}/" for layer in LAYERS}
        for name in sorted(files - named):
            problems.append(f"{folder}{name} is not in the layer table")
        for sub in sorted(subfolders):
            if not any(n == sub or n.startswith(sub) for n in named):
                problems.append(f"{folder}{sub} is not in the layer table")
        for name in sorted(named):
            own = name.endswith(".py") or name.split("/")[0] + "/" in subfolders  # not services/... or js/...
            if own and not (base / name).exists():
                problems.append(f"the layer table names {folder}{name}, which does not exist")
    assert not problems, "docs/ARCHITECTURE.md:\n" + "\n".join(problems)


def make_targets() -> set[str]:
    return set(re.findall(r"^([A-Za-z][\w-]*):", (ROOT / "Makefile").read_text(), flags=re.M))


@pytest.mark.parametrize("doc", DOCS, ids=rel)
def test_every_make_target_named_exists(doc: Path) -> None:
    named = {m for code in code_of(doc.read_text()) for m in re.findall(r"(?<![\w-])make ([a-z][\w-]*)", code)}
    assert not named - make_targets(), f"{rel(doc)} names make targets the Makefile lacks: {sorted(named - make_targets())}"


@cache
def commands() -> dict[str, set[str]]:
    """``coop-sim`` subcommand -> its own subcommands (or the choices of its first positional)."""
    from coop_sim.apps.cli import build_parser

    def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                return dict(action.choices)
        return {}

    out = {}
    for name, sub in subparsers(build_parser()).items():
        second = set(subparsers(sub))
        positional = [a for a in sub._actions if not a.option_strings and a.choices and a.dest != "help"]
        if not second and positional:
            second = set(positional[0].choices)  # type: ignore[arg-type]
        out[name] = second
    return out


@pytest.mark.parametrize("doc", DOCS, ids=rel)
def test_every_command_named_exists(doc: Path) -> None:
    problems = []
    for code in code_of(doc.read_text()):
        for first, second in re.findall(r"(?<![\w-])coop-sim ([a-z][\w-]*)(?: ([a-z][\w-]*))?", code):
            if first not in commands():
                problems.append(f"coop-sim {first}")
            elif commands()[first] and second and second not in commands()[first]:
                problems.append(f"coop-sim {first} {second}")
    assert not problems, f"{rel(doc)} names commands the CLI lacks: {sorted(set(problems))}"


def named_paths(text: str) -> set[str]:
    """Paths from the top of the repository (``services/...``, ``coop_sim/...``), placeholders left out."""
    found = set()
    for m in re.finditer(rf"(?<![\w./-])((?:{'|'.join(TOP_FOLDERS)})/[\w./*-]*)", text):
        path = m.group(1).rstrip(".")
        after = text[m.end() : m.end() + 1]
        if after in ("<", "{") or re.search(r"/[A-Z]+(\.|/|$)", path):
            continue  # a placeholder: gaze/<scenario>.gaze.jsonl, scenarios/NAME.toml
        found.add(path)
    return found


@pytest.mark.parametrize("doc", DOCS, ids=rel)
def test_every_file_named_exists(doc: Path) -> None:
    missing = [p for p in sorted(named_paths(doc.read_text())) if not any(ROOT.glob(p.rstrip("/")))]
    assert not missing, f"{rel(doc)} names files that do not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=rel)
def test_every_package_module_named_exists(doc: Path) -> None:
    """``transport/payload.py`` in a code span is ``coop_sim/transport/payload.py``."""
    missing = []
    for code in code_of(doc.read_text()):
        for path in re.findall(rf"(?<![\w./-])((?:{'|'.join(LAYERS)})/[\w/]+\.py)\b", code):
            if not (PACKAGE / path).is_file():
                missing.append(path)
    assert not missing, f"{rel(doc)} names modules of coop_sim/ that do not exist: {sorted(set(missing))}"


@cache
def top_level_names(module: Path) -> set[str]:
    names = set()
    for node in parsed(module).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def resolves(dotted: str) -> bool:
    """``coop_sim.a.b`` is a module or package and ``coop_sim.a.b.Name`` a name defined in one."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        base = ROOT.joinpath(*parts[:i])
        module = base / "__init__.py" if base.is_dir() else base.with_suffix(".py")
        if module.is_file():
            return i == len(parts) or parts[i] in top_level_names(module)
    return False


@pytest.mark.parametrize("doc", DOCS, ids=rel)
def test_every_dotted_name_named_exists(doc: Path) -> None:
    pattern = rf"\bcoop_sim\.(?:{'|'.join((*LAYERS, 'paths'))})\b(?:\.\w+)*"  # not coop_sim.toml, a file
    names = {m for code in code_of(doc.read_text()) for m in re.findall(pattern, code)}
    missing = sorted(n for n in names if not resolves(n))
    assert not missing, f"{rel(doc)} names modules or names of coop_sim that do not exist: {missing}"


def test_every_page_module_is_named() -> None:
    """docs/ARCHITECTURE.md names each ES module of the HMI page (``driver.js``, ``js/contracts.js``)."""
    text = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    spans = set(code_of(text))
    missing = [p.name for p in sorted((ROOT / "services" / "hmi" / "js").glob("*.js")) if not {p.name, f"js/{p.name}"} & spans]
    assert not missing, f"docs/ARCHITECTURE.md does not name the page's modules {missing}"


def test_the_actors_reading_quotes_the_tables_figures() -> None:
    """ACTORS.md's sentences that quote the conditioning are rendered by the table's reader."""
    from coop_sim.evaluation.actors import reading, table

    rows = [{"family": "s1_truck_overtake", "mode": "automated", "seed": s, "cut_in_t_s": 5.5, "ahead_m": 3.0, "p_keep": 0.4,
             "p_left": 0.4 + 0.05 * s, "peak": 0.0, "hard": 0, "imposed": 0.0} for s in range(5)]  # fmt: skip
    assert reading(rows) == "- s1_truck_overtake automated: median difference 0.10, 1 of 5 at 0.2 or more"
    assert "0.10 [0.05, 0.15]" in table(rows) and "| 1/5 |" in table(rows)
