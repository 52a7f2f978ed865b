"""``coop-sim export-sumocfg``: a scenario as SUMO files that ``sumo-gui`` opens.

The scenario is set up as a run starts (the ego, the actors and the initial background traffic
inserted by SUMO), and what SUMO then holds is written as a routes file: one ``<vehicle>`` per
vehicle with its route, lane, position and speed, and one ``<vType>`` of its own (``type@id``, as
SUMO names the copy a run makes when it changes a vehicle) holding what a run sets per vehicle
with libsumo: its desired speed as ``maxSpeed`` (a run's ``setMaxSpeed``), the actors' lane-change
model parameters (``lcAssertive``, ...) and ``minGap``, and for an actor held to its lane (a run
sets lane-change mode 0) ``lcStrategic="-1"``, ``lcCooperative="0"``, ``lcSpeedGain="0"`` and
``lcKeepRight="0"``: no change of its own. Beside it, copies of the network and the vehicle types
and a ``.sumocfg`` naming them with relative paths (the folder can be moved). SUMO's own models
drive every vehicle there, the ego included (as in ``reactive`` mode). What plain SUMO cannot do
from these files is left out and said so, in the ``.sumocfg`` (an XML comment) and in a
``README.md`` beside it (:func:`left_out`): the scripted manoeuvres (triggers on the live traffic,
such as a gap to the ego, are coop-sim's), the ego's planner, the driver, the background inflow.
For a whole run as it happened, use ``coop-sim run --sumo-output fcd,lanechange``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from coop_sim import atomic
from coop_sim.scenario import loader
from coop_sim.scenario.model import TRIGGER_THRESHOLDS, ActorSpec, Scenario
from coop_sim.scenario.networks import VTYPES_FILE
from coop_sim.sim.traffic import spawn


def export_sumocfg(name_or_path: str, out: Path, *, seed: int | None = None, overrides: list[str] | None = None) -> Path:
    from coop_sim.sim.sumo import LANE_CHANGE_DURATION_S, SumoBackend

    sc = loader.load(name_or_path, seed=seed, overrides=overrides or [])
    with SumoBackend() as backend:
        corridor = backend.start(sc.network, step_length_s=sc.step_length_s, seed=sc.seed, world_range_m=sc.world_range_m)
        spawn(sc, corridor, backend)
        backend.step()
        vehicles = backend.departures()
    out.mkdir(parents=True, exist_ok=True)
    net = out / sc.network.net_file.name
    atomic.copy(sc.network.net_file, net)
    atomic.copy(VTYPES_FILE, out / VTYPES_FILE.name)
    routes = out / f"{sc.name}.rou.xml"
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- {sc.name} (seed {sc.seed}) exported by coop-sim export-sumocfg: the vehicles as a run starts; SUMO drives all of",
        f"     them; what a coop-sim run adds is left out: see {sc.name}.sumocfg and README.md -->",
        "<routes>",
    ]
    types = base_types()
    actors = {a.actor_id: a for a in sc.actors}
    for v in vehicles:
        own = vehicle_type(types[v["type"]], v, actors.get(v["id"]))
        lines.append("    <vType " + " ".join(f"{k}={quoteattr(val)}" for k, val in own.items()) + "/>")
        attrs = " ".join(f"{k}={quoteattr(str(v[k]))}" for k in ("id", "departLane", "departPos", "departSpeed"))
        lines.append(f'    <vehicle {attrs} type={quoteattr(own["id"])} depart="0.00">')
        lines.append(f"        <route edges={quoteattr(' '.join(v['edges']))}/>")
        lines.append("    </vehicle>")
    lines.append("</routes>")
    atomic.write_text(routes, "\n".join(lines) + "\n")
    cfg = out / f"{sc.name}.sumocfg"
    missing = left_out(sc)
    comment = "\n".join(f"     - {line}" for line in missing).replace("--", "- -")  # "--" may not appear in an XML comment
    atomic.write_text(
        out / "README.md",
        f"# {sc.name} for plain SUMO\n\n{sc.description}.\n\n"
        f"`sumo-gui -c {cfg.name}` runs the scenario (seed {sc.seed}) from the vehicles as a coop-sim run starts; SUMO's own models "
        "drive every vehicle, the ego included (as coop-sim's `reactive` mode does). Left out, because plain SUMO cannot do it "
        "from these files:\n\n" + "".join(f"- {line}\n" for line in missing) + "\nFor a whole run as it happened: "
        f"`coop-sim run {sc.name} --mode automated --sumo-output fcd,lanechange --out DIR`.\n",
    )
    atomic.write_text(
        cfg,
        f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- {sc.name}: {sc.description}.
     SUMO's own models drive every vehicle, the ego included (coop-sim's reactive mode). Left out (README.md):
{comment} -->
<configuration>
    <input>
        <net-file value="{net.name}"/>
        <additional-files value="{VTYPES_FILE.name}"/>
        <route-files value="{routes.name}"/>
    </input>
    <time>
        <begin value="0"/>
        <end value="{sc.duration_s:g}"/>
        <step-length value="{sc.step_length_s:g}"/>
    </time>
    <processing>
        <lanechange.duration value="{LANE_CHANGE_DURATION_S:g}"/>
        <collision.action value="warn"/>
        <insertion-checks value="collision"/>
    </processing>
    <random_number>
        <seed value="{sc.seed}"/>
    </random_number>
</configuration>
""",
    )
    return cfg


#: An actor held to its lane (a run's lane-change mode 0) in LC2013's terms: no strategic change
#: (-1 turns them off), and neither cooperative, speed-gain nor keep-right changes (0).
HELD = {"lcStrategic": "-1", "lcCooperative": "0", "lcSpeedGain": "0", "lcKeepRight": "0"}


def base_types() -> dict[str, dict[str, str]]:
    """The vehicle types of ``sumo_nets/vtypes.add.xml``: id -> attributes."""
    return {t.attrib["id"]: dict(t.attrib) for t in ET.parse(VTYPES_FILE).getroot().iter("vType")}


def vehicle_type(base: dict[str, str], v: dict[str, Any], actor: ActorSpec | None) -> dict[str, str]:
    """A vehicle's own ``<vType>``: its type's attributes and what the run sets for it (its desired
    speed, the actor's lane-change model and ``minGap``, held to its lane)."""
    own = {**base, "id": f"{base['id']}@{v['id']}", "maxSpeed": str(v["maxSpeed"])}
    if actor is not None:
        own.update({k: f"{value:g}" for k, value in actor.lane_change_model})
        if actor.min_gap_m is not None:
            own["minGap"] = f"{actor.min_gap_m:g}"
    if v["lane_change_mode"] == 0:
        own.update(HELD)
    return own


def left_out(sc: Scenario) -> list[str]:
    """What a coop-sim run of ``sc`` has that the exported files leave out, one line each."""
    lines = ["the ego's prediction, planner and behaviour selection (automated and cooperative modes)"]
    for m in sc.manoeuvres:
        t = m.trigger
        sign = ">=" if t.kind == "gap_acceptable" else "<="
        when = f"at {t.threshold:g} s" if t.kind == "time" else f"when {t.kind} {sign} {t.threshold:g} ({TRIGGER_THRESHOLDS[t.kind]})"
        if t.not_before_s > 0:
            when += f", not before {t.not_before_s:g} s"
        speed = f", then desired speed {m.desired_speed_mps:g} m/s" if m.desired_speed_mps is not None else ""
        if m.lane_change_model:
            speed += ", lane-change model " + ", ".join(f"{k} {v:g}" for k, v in m.lane_change_model)
        how = f", forced: {m.forced}" if m.forced is not None else ", its lane-change model deciding when"
        lines.append(f"manoeuvre {m.index}: {m.actor_id} {m.action.replace('_', ' ')} {when}{speed}{how} (a trigger on the live traffic)")
    if sc.driver is not None or sc.injections:
        lines.append("the driver's gaze and button presses, and the injected predictions (cooperative mode)")
    if sc.background is not None and sc.background.inflow_veh_per_h > 0:
        lines.append(
            f"the background inflow at the corridor start ({sc.background.inflow_veh_per_h:g} veh/h; only the vehicles on the road at the start are here)"
        )
    return lines
