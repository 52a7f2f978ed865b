"""Provenance a reader can check: every generated doc (one with a reader's ``<!-- NAME:begin -->``
block) names the commits its runs were made at, each one in the repository (an ancestor of HEAD),
and the exact command that wrote each of its blocks (``--out`` the doc itself).

Skipped outside a full git checkout (an installed wheel, a shallow clone): there is no history to
check a commit against. ``AWAITING_REGENERATION`` lists the docs made before this check; each is
expected to fail it (strictly: one that passes must leave the list) until its runs are made again
(the Makefile's ``eval-*`` targets; ``coop_sim.evaluation.docs`` writes the provenance itself).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from coop_sim.evaluation.docs import READERS

ROOT = Path(__file__).resolve().parents[2]
BLOCK = re.compile(r"<!-- (\w+):begin -->")
COMMITS = re.compile(r"\bcommits?\s+((?:`[0-9a-f]{7,40}`(?:,\s*|\s+and\s+)?)+)")
#: Docs made before the check, whose runs must be made again (named in the issue that asked for it).
AWAITING_REGENERATION: set[str] = set()


def generated_docs() -> list[Path]:
    return sorted(p for p in (ROOT / "docs").glob("*.md") if BLOCK.search(p.read_text()))


def git(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=False, timeout=30)


def full_checkout() -> bool:
    if shutil.which("git") is None or git("rev-parse", "--is-inside-work-tree").stdout.strip() != "true":
        return False
    return git("rev-parse", "--is-shallow-repository").stdout.strip() == "false"


def commands(text: str) -> list[str]:
    """The doc's code (inline spans and fenced blocks, one command a line), whitespace made single."""
    fenced = re.findall(r"^```[^\n]*\n(.*?)^```", text, flags=re.S | re.M)
    prose = re.sub(r"^```[^\n]*\n.*?^```", "", text, flags=re.S | re.M)
    lines = [ln.split("  #")[0] for block in fenced for ln in block.splitlines()]
    return [" ".join(c.split()) for c in [*lines, *re.findall(r"`([^`]+)`", prose)]]


def writers(block: str, doc: str) -> list[str]:
    """The commands that write ``block`` into ``docs/doc`` (any one of them will do)."""
    out = [f"python -m coop_sim.evaluation.docs {name} " for name, (b, _) in READERS.items() if b == block]
    if block == "eval_selection":
        out.append("python -m coop_sim.evaluation.selection_accuracy ")
    return out


def problems(path: Path) -> list[str]:
    text = path.read_text()
    found = []
    named = [h for group in COMMITS.findall(text) for h in re.findall(r"[0-9a-f]{7,40}", group)]
    if not named:
        found.append("names no commit (write it: 'commit `abc1234`')")
    for sha in named:
        if git("rev-parse", "--verify", "--quiet", f"{sha}^{{commit}}").returncode != 0:
            found.append(f"names commit {sha}, which is not in the repository")
        elif git("merge-base", "--is-ancestor", sha, "HEAD").returncode != 0:
            found.append(f"names commit {sha}, which is not an ancestor of HEAD")
    cmds = commands(text)
    for block in BLOCK.findall(text):
        if block.endswith("_provenance"):
            continue
        starts = writers(block, path.name)
        if not any(c.startswith(s) and f"--out docs/{path.name}" in c for c in cmds for s in starts):
            found.append(
                f"block {block}: no exact command writing it ({' or '.join(s.strip() for s in starts) or 'no reader'} ... --out docs/{path.name})"
            )
    return found


@pytest.mark.parametrize("path", generated_docs(), ids=lambda p: p.name)
def test_a_generated_doc_names_its_commits_and_its_command(path: Path, request: pytest.FixtureRequest) -> None:
    if not full_checkout():
        pytest.skip("not a full git checkout: no history to check the doc's commits against")
    if path.name in AWAITING_REGENERATION:
        request.applymarker(pytest.mark.xfail(reason="made before the provenance check: regenerate it", strict=True))
    found = problems(path)
    assert not found, f"docs/{path.name}: " + "; ".join(found)


def test_the_check_refuses_a_commit_outside_the_repository_and_a_missing_command(tmp_path: Path) -> None:
    if not full_checkout():
        pytest.skip("not a full git checkout")
    head = git("rev-parse", "--short", "HEAD").stdout.strip()
    doc = tmp_path / "X.md"
    good = f"Runs made at commit `{head}`; written by `python -m coop_sim.evaluation.docs actors --dataset d --out docs/X.md`.\n"
    doc.write_text(good + "<!-- actors:begin -->\n|a|\n<!-- actors:end -->\n")
    assert problems(doc) == []
    doc.write_text(good.replace(head, "499d96e") + "<!-- actors:begin -->\n<!-- actors:end -->\n")
    assert problems(doc) == ["names commit 499d96e, which is not in the repository"]
    doc.write_text(f"At commit `{head}`.\n<!-- actors:begin -->\n<!-- actors:end -->\n")
    assert len(problems(doc)) == 1 and "no exact command" in problems(doc)[0]


def test_the_docs_writer_stamps_the_runs_commits_and_its_command() -> None:
    from types import SimpleNamespace

    from coop_sim.evaluation.docs import provenance

    rows = SimpleNamespace(rows=[{"git_revision": "abc1234"}, {"git_revision": "abc1234"}, {"git_revision": None}])
    line = provenance(rows, ["actors", "--dataset", "results/eval", "--out", "docs/ACTORS.md"])  # type: ignore[arg-type]
    assert (
        line
        == "Runs made at commit `abc1234`; this block written by `python -m coop_sim.evaluation.docs actors --dataset results/eval --out docs/ACTORS.md`."
    )
    assert COMMITS.findall(line)
    assert "python -m coop_sim.evaluation.docs actors --dataset results/eval --out docs/ACTORS.md" in commands(line)
