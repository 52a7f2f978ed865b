"""The package's layering, read from its imports (every import statement, inside functions too).

Layers, lowest first: a module may import its own layer and the ones below, never one above, and
the module graph has no cycle. Each third-party adapter library is imported only by the modules
ADAPTERS names for it (one, for most).
Run alone for the report: ``python -m pytest -q tests/unit/test_architecture.py -s``.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

from tests.helpers import parsed

PACKAGE = Path(__file__).resolve().parents[2] / "coop_sim"

#: The data flow, lowest layer first (the top-level modules ``paths``, ``atomic``, ``toml_text``, ``revision`` and ``__init__`` are layer 0).
LAYERS = (
    "contracts", "world", "transport", "perception", "prediction", "planning", "human", "scenario", "control", "sim",
    "results", "cosim", "hmi", "bridges", "evaluation", "study", "apps",
)  # fmt: skip
#: Third-party library -> the module allowed to import it (numpy is the common array vocabulary);
#: scipy has four: the planner's QP matrices, the evaluation's statistics, the sweeps' Latin hypercubes,
#: the study report's within-subject tests.
ADAPTERS: dict[str, str | tuple[str, ...]] = {
    "libsumo": "coop_sim.sim.sumo",
    "zenoh": "coop_sim.transport.zenoh_bus",  # its sessions and buses (the integrators' example is docs/examples/)
    "pylsl": "coop_sim.transport.lsl",  # the tracker bridge's inlets, the study's outlets and marker feed
    "clarabel": "coop_sim.planning.clarabel_solver",
    "pyarrow": "coop_sim.results.parquet_io",
    "filterpy": (),  # the tests' reference of the tracker only
    "scipy": (
        "coop_sim.planning.qp",
        "coop_sim.planning.lateral_qp",
        "coop_sim.evaluation.tables",
        "coop_sim.apps.sweep",
        "coop_sim.study.statistics",
    ),
    "statsmodels": "coop_sim.study.statistics",  # the study report's ANOVA, Holm, power and mixed model
    "pandas": "coop_sim.study.statistics",  # statsmodels' AnovaRM takes a DataFrame
    "pyxdf": "coop_sim.study.xdf",  # a session's LabRecorder file (the dev extra's)
    "matplotlib": "coop_sim.evaluation.figures",
    "jinja2": "coop_sim.results.html",  # the batch report's and the study report's pages
    "aiohttp": ("coop_sim.hmi.web", "coop_sim.study.console"),  # the HMI and the study console
    "playwright": "coop_sim.apps.headless",
    "imageio_ffmpeg": "coop_sim.apps.capture",
    "PIL": "coop_sim.apps.capture",
    "sumolib": "coop_sim.sim.sumo_files",
    "ray": "coop_sim.apps.ray_engine",
    "cryptography": "coop_sim.transport.credentials",
}
#: Arrows that must never exist (the ``never`` of the project's boundaries drawing): part -> part it
#: must not reach, directly or through any other module of the package, and why.
NEVER = (
    ("human", "prediction", "the driver stage returns intents; prediction applies them"),
    ("prediction", "human", "prediction knows no driver"),
    ("planning", "human", "the planner cannot tell who predicted a lane change"),
    ("evaluation", "cosim", "evaluations read datasets, they never simulate"),
    ("evaluation", "sim", "evaluations read datasets, they never simulate"),
    ("hmi", "sim", "the HMI shows scenes; it never steps SUMO"),
    ("prediction", "cosim", "no stage calls back into the loop"),
    ("planning", "cosim", "no stage calls back into the loop"),
    ("human", "cosim", "no stage calls back into the loop"),
    ("results", "planning", "a metric's meaning does not depend on the planner under test"),
    ("bridges", "cosim", "a bridge is its own program: it speaks over the bus only"),
    ("bridges", "sim", "a bridge is its own program: it never steps SUMO"),
    ("study", "sim", "a study runs drives through the runner, never SUMO itself"),
    ("hmi", "cosim", "the HMI shows scenes from the bus"),
)
#: Pure stages: never import an adapter library, even through a lower layer's adapter module.
PURE = ("world", "perception", "prediction", "planning", "human", "results.metrics", "results.recording")


def modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        if "_data" in p.relative_to(PACKAGE).parts:
            continue
        parts = ("coop_sim", *p.relative_to(PACKAGE).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def imports_of(path: Path, name: str) -> set[str]:
    """Every absolute module an import statement of the file names (``from a import b`` -> a, a.b)."""
    found = set()
    for node in ast.walk(parsed(path)):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                raise AssertionError(f"{name}: relative import; use absolute coop_sim.* imports")
            assert node.module is not None
            found.add(node.module)
            found |= {f"{node.module}.{a.name}" for a in node.names}
    return found


def layer(module: str) -> int:
    parts = module.split(".")
    return LAYERS.index(parts[1]) + 1 if len(parts) > 1 and parts[1] in LAYERS else 0


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = modules()
    return {name: {m for m in imports_of(path, name) if m in mods} for name, path in mods.items()}


def test_every_module_is_in_a_layer() -> None:
    stray = [
        m
        for m in modules()
        if m.count(".") >= 1 and layer(m) == 0 and m not in ("coop_sim.paths", "coop_sim.atomic", "coop_sim.toml_text", "coop_sim.revision")
    ]
    assert not stray, f"modules outside the layers {LAYERS}: {stray}"


def test_no_upward_import(graph) -> None:
    upward = sorted(
        f"{m} (layer {LAYERS[layer(m) - 1] if layer(m) else 'top'}) imports {d} (layer {LAYERS[layer(d) - 1]})"
        for m, deps in graph.items()
        for d in deps
        if layer(d) > layer(m)
    )
    print(f"\n{sum(len(d) for d in graph.values())} imports between {len(graph)} modules; upward: {len(upward)}")
    assert not upward, "\n".join(upward)


def test_no_import_cycle(graph) -> None:
    state: dict[str, int] = defaultdict(int)  # 0 new, 1 on the stack, 2 done
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if d == m or d.startswith(m + "."):
                continue  # a package importing its own submodule
            if state[d] == 1:
                cycles.append([*stack[stack.index(d) :], d])
            elif state[d] == 0:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if state[m] == 0:
            visit(m)
    print(f"\ncycles: {len(cycles)}")
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_each_adapter_library_is_imported_by_one_module() -> None:
    mods = modules()
    users: dict[str, set[str]] = defaultdict(set)
    for name, path in mods.items():
        for imported in imports_of(path, name):
            top = imported.split(".")[0]
            if top in ADAPTERS:
                users[top].add(name)
    allowed = {lib: set(m) if isinstance(m, tuple) else {m} for lib, m in ADAPTERS.items()}
    wrong = {lib: sorted(u) for lib, u in users.items() if not u <= allowed[lib]}
    assert not wrong, f"adapter libraries imported outside their one module: {wrong}"


def test_pure_stages_reach_no_adapter(graph) -> None:
    """Prediction, planning, the human stage, metrics ... never load libsumo, zenoh or pyarrow, not
    even through another module (Clarabel is reached only through the solver the planner is given)."""
    adapters = {m for v in ADAPTERS.values() for m in (v if isinstance(v, tuple) else (v,))}
    adapters -= {"coop_sim.planning.clarabel_solver", "coop_sim.planning.qp", "coop_sim.planning.lateral_qp"}

    def reach(m: str, seen: set[str]) -> set[str]:
        for d in graph[m]:
            if d not in seen:
                seen.add(d)
                reach(d, seen)
        return seen

    bad = {
        m: sorted(reach(m, set()) & adapters)
        for m in graph
        if any(m == f"coop_sim.{p}" or m.startswith(f"coop_sim.{p}.") for p in PURE) and reach(m, set()) & adapters
    }
    assert not bad, bad


#: What an evaluation must never reach: the simulator, the loop, the runs' executors and engines,
#: process pools. The evaluations read datasets that ``coop-sim batch`` and ``sweep`` made.
SIMULATING = (
    "coop_sim.sim", "coop_sim.cosim", "coop_sim.control", "coop_sim.apps", "libsumo", "multiprocessing", "concurrent.futures", "ray",
)  # fmt: skip


def test_no_evaluation_simulates() -> None:
    """No module of ``evaluation/`` imports the simulator, the loop, an engine or a process pool,
    directly or through another module of the package."""
    mods = modules()
    graph = {name: imports_of(path, name) for name, path in mods.items()}

    def reach(m: str, seen: set[str]) -> set[str]:
        for d in graph.get(m, set()):
            if d not in seen:
                seen.add(d)
                reach(d, seen)
        return seen

    def simulating(m: str) -> bool:
        return any(m == s or m.startswith(s + ".") for s in SIMULATING)

    bad = {m: sorted(d for d in reach(m, set()) if simulating(d)) for m in mods if m.startswith("coop_sim.evaluation")}
    bad = {m: d for m, d in bad.items() if d}
    print(f"\nevaluation modules: {sum(1 for m in mods if m.startswith('coop_sim.evaluation'))}, simulating: {len(bad)}")
    assert not bad, bad


def _in(module: str, part: str) -> bool:
    return module == f"coop_sim.{part}" or module.startswith(f"coop_sim.{part}.")


def forbidden_arrows(graph: dict[str, set[str]]) -> list[str]:
    """Each NEVER arrow that exists: a module of the first part reaching one of the second, with
    the chain of imports that gets there."""

    def chain(start: str, part: str) -> list[str] | None:
        seen, todo = {start}, [[start]]
        while todo:
            path = todo.pop(0)
            for d in sorted(graph.get(path[-1], ())):
                if _in(d, part):
                    return [*path, d]
                if d not in seen:
                    seen.add(d)
                    todo.append([*path, d])
        return None

    found = []
    for src, dst, why in NEVER:
        for m in sorted(graph):
            if _in(m, src) and (c := chain(m, dst)):
                found.append(f"{src} -> {dst} ({why}): {' -> '.join(c)}")
    return found


def test_no_forbidden_arrow(graph) -> None:
    """No module of a part reaches a part it must never reach: the metrics (``results/``) never
    import the planner they measure, evaluations never simulate, no stage calls back into the loop."""
    found = forbidden_arrows(graph)
    print(f"\nforbidden arrows: {len(NEVER)} checked, {len(found)} found")
    assert not found, "\n".join(found)


def test_a_forbidden_arrow_is_refused() -> None:
    """The check sees an import of the planner from the metrics, straight or through another module."""
    assert forbidden_arrows({"coop_sim.results.metrics": {"coop_sim.planning.qp"}, "coop_sim.planning.qp": set()})
    chained = {"coop_sim.results.metrics": {"coop_sim.world.x"}, "coop_sim.world.x": {"coop_sim.planning.occupancy"}}
    assert forbidden_arrows(chained) == [
        "results -> planning (a metric's meaning does not depend on the planner under test): "
        "coop_sim.results.metrics -> coop_sim.world.x -> coop_sim.planning.occupancy"
    ]
