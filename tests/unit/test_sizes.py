"""Size limits of coop_sim/: no file over 400 lines unless it is one concern, no function over 80.

A long file is usually two concerns that a reader must tell apart; a long function, steps that want
names. The exceptions are listed here with their reason, so that a new one is a decision, not drift.
Argparse builders are exempt: a parser is a flat list of options, longer is not harder to read.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.helpers import parsed

PACKAGE = Path(__file__).resolve().parents[2] / "coop_sim"
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 80
#: A file of one concern may be longer, up to this.
MAX_ONE_CONCERN_LINES = 500
#: Files allowed over MAX_FILE_LINES, each one concern, with its reason.
ONE_CONCERN = {
    "transport/zenoh_bus.py": "the Zenoh adapter: the only zenoh importer, its sessions' configs and its buses",
    "human/lsl_mapping.py": "the LSL mapping files: reading every table of one file and applying it to one sample",
    "sim/sumo.py": "the SUMO adapter: the only libsumo importer, each method one libsumo call pattern",
}


def sources() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "_data" not in p.relative_to(PACKAGE).parts)


def is_argparse_builder(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    calls = {n.func.attr for n in ast.walk(fn) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)}
    return "add_argument" in calls and bool(calls & {"add_parser", "add_subparsers", "add_argument_group"})


def test_no_file_over_the_limit_unless_one_concern() -> None:
    too_long = []
    for path in sources():
        name, lines = str(path.relative_to(PACKAGE)), len(path.read_text().splitlines())
        limit = MAX_ONE_CONCERN_LINES if name in ONE_CONCERN else MAX_FILE_LINES
        if lines > limit:
            too_long.append(f"coop_sim/{name}: {lines} lines (at most {limit})")
    assert not too_long, "split these by concern, or name the one concern in ONE_CONCERN:\n" + "\n".join(too_long)


def test_every_one_concern_exception_is_still_needed() -> None:
    for name in ONE_CONCERN:
        path = PACKAGE / name
        assert path.is_file(), f"ONE_CONCERN names coop_sim/{name}, which does not exist"
        assert len(path.read_text().splitlines()) > MAX_FILE_LINES, f"coop_sim/{name} fits the limit now: drop it from ONE_CONCERN"


def test_no_function_over_the_limit() -> None:
    too_long = []
    for path in sources():
        for node in ast.walk(parsed(path)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not is_argparse_builder(node):
                assert node.end_lineno is not None
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    too_long.append(f"coop_sim/{path.relative_to(PACKAGE)}:{node.lineno} {node.name}: {lines} lines")
    assert not too_long, f"functions over {MAX_FUNCTION_LINES} lines (name their steps as functions):\n" + "\n".join(too_long)
