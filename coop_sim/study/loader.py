"""Reading and checking a study file (``studies/*.toml``; the format is in ``studies/README.md``).

Every error names the file, the field and the fix, as scenario loading does (the same typed
access, :class:`coop_sim.scenario.toml_table.Table`). Scenario names are checked against their
files, and the questionnaires named are read from the study's ``questionnaire_dir``.
"""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path
from typing import Any

import tomli_w

from coop_sim import toml_text
from coop_sim.contracts.errors import ScenarioError
from coop_sim.planning.registry import flatten_table
from coop_sim.scenario import loader as scenario_loader
from coop_sim.scenario.toml_table import Table
from coop_sim.study import questionnaires
from coop_sim.study.model import (
    DATA_RULES,
    DEFAULT_STYLES,
    DIRECTIONS,
    EFFECT_TERMS,
    LAYER_LEVELS,
    OBJECTIVE_MEASURES,
    ORDER_SCHEMES,
    SCENARIO_ORDERS,
    STUDY_MODES,
    STYLES,
    Condition,
    Hypothesis,
    Practice,
    ResponseModel,
    SessionPlan,
    StopRule,
    Study,
)
from coop_sim.study.questionnaires import Questionnaire


def resolve(name: str) -> Path:
    """A study given by path, or by name: ``studies/NAME.toml`` below the working directory, else
    the package's own (``coop-sim list studies``)."""
    path = Path(name)
    if path.suffix != ".toml":
        from coop_sim.paths import studies_dir

        here = Path("studies") / f"{name}.toml"
        path = here if here.is_file() else studies_dir() / f"{name}.toml"
    if not path.is_file():
        raise ScenarioError(f"{name}: no such study file; give a path to a .toml file or a name in studies/ (coop-sim list studies)")
    return path


def _levels(t: Table, key: str, allowed: tuple[str, ...], default: Any = ...) -> tuple[str, ...]:
    raw = t.raw(key, default)
    if not isinstance(raw, list) or not raw or not all(isinstance(v, str) for v in raw):
        raise t.fail(key, f"expected a non-empty list of levels, got {raw!r}", f"write e.g. {key} = {list(allowed)}")
    for v in raw:
        if v not in allowed:
            raise t.fail(key, f"unknown level {v!r}", f"use any of {', '.join(allowed)}")
    if len(set(raw)) != len(raw):
        raise t.fail(key, "a level is named twice", "name each level once")
    return tuple(raw)


def _names(t: Table, key: str, known: set[str], what: str, default: Any = ...) -> tuple[str, ...]:
    raw = t.raw(key, default)
    if not isinstance(raw, list) or not all(isinstance(v, str) for v in raw):
        raise t.fail(
            key, f"expected a list of {what} names, got {raw!r}", f'write e.g. {key} = ["{sorted(known)[0] if known else "name"}"]'
        )
    for v in raw:
        if v not in known:
            raise t.fail(key, f"no {what} {v!r}", f"use one of {', '.join(sorted(known))}")
    return tuple(raw)


def _conditions(t: Table) -> tuple[Condition, ...]:
    f = t.table("factors")
    assert f is not None
    modes = _levels(f, "mode", STUDY_MODES)
    layers = _levels(f, "layers", LAYER_LEVELS, ["on"])
    f.done()
    return tuple(Condition(mode=m, layers=lay, label=m if len(layers) == 1 else f"{m}-layers_{lay}") for m in modes for lay in layers)


def _scenario(t: Table, key: str, name: str) -> str:
    try:
        scenario_loader.load(name)
    except ScenarioError as exc:
        raise t.fail(key, f"scenario {name!r} does not load ({exc})", "name a scenario in scenarios/ or a path to one") from None
    return name


def _overrides(d: Table, scenarios: tuple[str, ...]) -> tuple[str, ...]:
    raw = d.raw("set", [])
    if not isinstance(raw, list) or not all(isinstance(v, str) for v in raw):
        raise d.fail("set", f"expected a list of overrides, got {raw!r}", 'write e.g. set = ["duration_s=20"]')
    for s in scenarios:
        try:
            scenario_loader.load(s, overrides=list(raw))
        except ScenarioError as exc:
            raise d.fail("set", f"{s} does not load with these overrides ({exc})", "give dotted scenario paths as --set does") from None
    return tuple(raw)


def _planner(t: Table, scenarios: tuple[str, ...]) -> tuple[str, ...]:
    """``[planner]``: the planner of every drive (``name`` and its parameters), as overrides; checked
    by loading each scenario with them (an unknown planner or parameter names the valid ones)."""
    raw = t.raw("planner", {})
    if not isinstance(raw, dict):
        raise t.fail(
            "planner", f"expected a table, got {raw!r}", 'write [planner] with name = "..." and its parameters (coop-sim list planners)'
        )
    overrides = tuple(f"planner.{k}={tomli_w.dumps({'v': v}).removeprefix('v = ').strip()}" for k, v in flatten_table(raw).items())
    for s in scenarios:
        try:
            scenario_loader.load(s, overrides=list(overrides))
        except ScenarioError as exc:
            raise t.fail(
                "planner", f"{s} does not load with it ({exc})", "name a planner and parameters of coop-sim list planners"
            ) from None
    return overrides


def _drives(t: Table) -> tuple[tuple[str, ...], tuple[int, ...] | str, str, int, tuple[str, ...], str]:
    d = t.table("drives")
    assert d is not None
    raw = d.raw("scenarios")
    if not isinstance(raw, list) or not raw or not all(isinstance(v, str) for v in raw):
        raise d.fail(
            "scenarios", f"expected a non-empty list of scenario names, got {raw!r}", 'write e.g. scenarios = ["s1_truck_overtake"]'
        )
    scenarios = tuple(_scenario(d, "scenarios", s) for s in raw)
    if len(set(scenarios)) != len(scenarios):
        raise d.fail("scenarios", "a scenario is named twice", "name each once; use variants or repetitions for more drives")
    variants = d.raw("variants", "nominal")
    if variants == "nominal":
        variants = (0,)
    elif isinstance(variants, list) and variants and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in variants):
        variants = tuple(variants)
    elif variants != "per_participant":
        raise d.fail("variants", f"unknown value {variants!r}", 'write "nominal", "per_participant" or a list of seeds such as [0, 3]')
    order = d.string("order", "fixed", choices=SCENARIO_ORDERS)
    reps = d.integer("repetitions", 1, lo=1, hi=20)
    overrides = _overrides(d, scenarios)
    driver_layers = d.raw("driver_layers", "off")
    if driver_layers not in LAYER_LEVELS:
        raise d.fail(
            "driver_layers", f'expected "on" or "off", got {driver_layers!r}',
            'write driver_layers = "on" (the driver view shows the GUI\'s layers too) or "off" (on the GUI screen only, the default)',
        )  # fmt: skip
    d.done()
    return scenarios, variants, order, reps, overrides, driver_layers


def _practice(t: Table, known_q: set[str]) -> Practice | None:
    p = t.table("practice", None)
    if p is None:
        return None
    out = Practice(
        scenario=_scenario(p, "scenario", p.string("scenario")),
        mode=p.string("mode", "cooperative", choices=STUDY_MODES),
        seed=p.integer("seed", 0, lo=0),
        questionnaires=_names(p, "questionnaires", known_q, "questionnaire", []),
    )
    p.done()
    return out


def _instructions(t: Table) -> tuple[tuple[str, str], ...]:
    i = t.table("instructions", {})
    assert i is not None
    keys = ("welcome", "practice", "end", *STUDY_MODES)
    out = tuple((k, i.string(k, "")) for k in keys)
    i.done()
    return out


def _session(t: Table, known_q: set[str], base: Path, consent_dir: Path | None) -> SessionPlan:
    """``[session]``: the stages around the drives. ``consent`` is a text file relative to the study
    file (read from ``consent_dir`` when given: a dataset's own copy)."""
    s = t.table("session", {})
    assert s is not None
    name = s.string("consent", "")
    text = ""
    if name:
        path = (consent_dir / Path(name).name) if consent_dir is not None else base / name
        try:
            text = path.read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise s.fail(
                "consent", f"cannot read {path} ({exc.__class__.__name__})", "give a UTF-8 text file relative to the study file"
            ) from None
        if not text:
            raise s.fail("consent", f"{path} is empty", "write the consent text the participant agrees to")
    before = _names(s, "before", known_q, "questionnaire", [])
    after = _names(s, "after", known_q, "questionnaire", [])
    rules = []
    raw = s.raw("stop_rules", [])
    if not isinstance(raw, list):
        raise s.fail(
            "stop_rules",
            f"expected [[session.stop_rules]] tables, got {raw!r}",
            "write [[session.stop_rules]] with questionnaire, score, above",
        )
    for i, entry in enumerate(raw):
        r = Table(entry, f"session.stop_rules[{i}]", t.origin)
        q = r.string("questionnaire")
        if q not in known_q:
            raise r.fail("questionnaire", f"no questionnaire {q!r}", f"use one of {', '.join(sorted(known_q))}")
        rules.append(StopRule(questionnaire=q, score=r.string("score"), above=r.number("above")))
        r.done()
    plan = SessionPlan(
        consent=text, consent_file=str(path) if name else "", before=before, after=after, stop_rules=tuple(rules),
        withdrawn=s.string("withdrawn", "exclude", choices=DATA_RULES), stopped=s.string("stopped", "analyse", choices=DATA_RULES),
    )  # fmt: skip
    s.done()
    return plan


def _check_stop_rules(t: Table, plan: SessionPlan, qs: tuple[Questionnaire, ...], asked: set[str]) -> None:
    """A stop rule reads a score its questionnaire has, of a questionnaire the session asks."""
    by_name = {q.name: q for q in qs}
    for i, rule in enumerate(plan.stop_rules):
        r = Table({}, f"session.stop_rules[{i}]", t.origin)
        if rule.questionnaire not in asked:
            raise r.fail("questionnaire", f"{rule.questionnaire!r} is never asked in this study",
                         "ask it in [session] before/after or [questionnaires] (or remove the rule)")  # fmt: skip
        scales = by_name[rule.questionnaire].scales
        if rule.score not in scales:
            raise r.fail(
                "score", f"{rule.questionnaire} has no score {rule.score!r}", f"use one of {', '.join(scales) or 'none (it is not scored)'}"
            )


def _hypotheses(t: Table, study: Study) -> tuple[Hypothesis, ...]:
    """``[[hypotheses]]``: each names a measure the report compares (an objective one, or a score of a
    questionnaire answered after drives), a contrast of the study's design (its name, or for mode x
    layers its effect: ``mode``, ``layers``, ``mode x layers``) and a direction."""
    from coop_sim.study.statistics import contrasts

    raw = t.raw("hypotheses", [])
    if not isinstance(raw, list):
        raise t.fail("hypotheses", f"expected [[hypotheses]] tables, got {raw!r}", "write [[hypotheses]] with measure, contrast, direction")
    drive_qs = {*study.after_drive, *study.after_block}
    measures = [*OBJECTIVE_MEASURES, *(f"{q.name}.{sc}" for q in study.questionnaires if q.name in drive_qs for sc in q.scales)]
    known = contrasts(study)
    names = {k.name: k.name for k in known} | {k.effect: k.name for k in known if k.effect}
    out = []
    for i, entry in enumerate(raw):
        h = Table(entry, f"hypotheses[{i}]", t.origin)
        measure = h.string("measure")
        if measure not in measures:
            raise h.fail("measure", f"the report compares no measure {measure!r}", f"use one of {', '.join(measures)}")
        contrast = h.string("contrast")
        if contrast not in names:
            raise h.fail("contrast", f"the design has no contrast {contrast!r}", "use one of " + "; ".join(f'"{n}"' for n in names))
        out.append(Hypothesis(name=h.string("name", f"H{i + 1}"), text=h.string("text", ""), measure=measure, contrast=names[contrast],
                              direction=h.string("direction", choices=DIRECTIONS), alpha=h.number("alpha", 0.05, lo=0.0001, hi=0.5)))  # fmt: skip
        h.done()
    if len({x.name for x in out}) != len(out):
        raise t.fail("hypotheses", "two hypotheses have the same name", "name each once (H1, H2, ...)")
    return tuple(out)


def _response_model(t: Table, constructs: set[str]) -> ResponseModel:
    r = t.table("response_model", {})
    assert r is not None
    base = ResponseModel()
    numbers = {
        name: r.number(name, getattr(base, name), lo=-5.0 if "effect" in name or "bonus" in name else 0.0, hi=5.0)
        for name in ResponseModel.__dataclass_fields__
        if name != "effects"
    }
    e = r.table("effects", {})
    assert e is not None
    effects = []
    for construct in sorted(e.data):
        if construct not in constructs:
            raise e.fail(construct, "no questionnaire of the study measures it", f"name one of {', '.join(sorted(constructs)) or 'none'}")
        c = e.table(construct)
        assert c is not None
        for k in c.data:
            if k not in EFFECT_TERMS:
                raise c.fail(k, "unknown term", f"use any of {', '.join(EFFECT_TERMS)}")
        effects.append((construct, tuple((k, c.number(k, lo=-5.0, hi=5.0)) for k in EFFECT_TERMS if k in c.data)))
        c.done()
    e.done()
    model = ResponseModel(**numbers, effects=tuple(effects))
    r.done()
    return model


def load(name: str | Path, questionnaire_dir: Path | None = None, consent_dir: Path | None = None) -> Study:
    """Read ``name`` (a path or a name in ``studies/``) and every questionnaire it names (from
    ``questionnaire_dir`` if given: a study dataset's own copies; its consent text from
    ``consent_dir``)."""
    path = resolve(str(name))
    origin = str(path)
    text = path.read_bytes()
    try:
        data = toml_text.parse(text)
    except toml_text.TomlError as exc:
        raise ScenarioError(f"{origin}: not valid TOML ({exc})") from None
    t = Table(data, "", origin)
    qdir = path.parent / t.string("questionnaire_dir", "questionnaires")
    qdir = questionnaire_dir or qdir
    known_q = {p.stem for p in qdir.glob("*.toml")}
    q = t.table("questionnaires", {})
    assert q is not None
    after_drive = _names(q, "after_drive", known_q, "questionnaire", [])
    after_block = _names(q, "after_block", known_q, "questionnaire", [])
    q.done()
    pauses = t.table("pauses", {})
    assert pauses is not None
    pause_drive = pauses.number("after_drive_s", 0.0, lo=0.0, hi=3600.0, unit=" s")
    pause_block = pauses.number("after_block_s", 0.0, lo=0.0, hi=3600.0, unit=" s")
    pauses.done()
    practice = _practice(t, known_q)
    plan = _session(t, known_q, path.parent, consent_dir)
    used = sorted({*after_drive, *after_block, *(practice.questionnaires if practice else ()), *plan.before, *plan.after})
    scenarios, variants, scenario_order, reps, overrides, driver_layers = _drives(t)
    cohort = t.table("cohort", {})
    assert cohort is not None
    styles = _levels(cohort, "styles", STYLES, list(DEFAULT_STYLES))
    cohort.done()
    qs = tuple(questionnaires.load(qdir / f"{n}.toml") for n in used)
    _check_stop_rules(t, plan, qs, set(used))
    conditions = _conditions(t)
    if driver_layers == "on" and all(c.layers == "off" for c in conditions):
        raise ScenarioError(
            f'{origin}: drives.driver_layers: "on", but no drive shows the GUI\'s layers ([factors] layers = ["off"]); '
            'remove driver_layers, or add "on" to [factors] layers'
        )
    study = Study(
        name=t.string("name"),
        title=t.string("title", ""),
        file=origin,
        file_sha256=hashlib.sha256(text).hexdigest(),
        conditions=conditions,
        scenarios=scenarios,
        variants=variants,
        scenario_order=scenario_order,
        overrides=overrides,
        planner=_planner(t, (*scenarios, *([practice.scenario] if practice else []))),
        repetitions=reps,
        practice=practice,
        order=t.string("order", "williams", choices=ORDER_SCHEMES),
        seed=t.integer("seed", 0, lo=0),
        pause_after_drive_s=pause_drive,
        pause_after_block_s=pause_block,
        after_drive=after_drive,
        after_block=after_block,
        questionnaires=qs,
        instructions=_instructions(t),
        styles=styles,
        responses=_response_model(t, {q.construct for q in qs}),
        session=plan,
        driver_layers=driver_layers,
    )
    study = replace(study, hypotheses=_hypotheses(t, study))
    t.done()
    return study
