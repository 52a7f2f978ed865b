"""``coop-sim export-sumocfg``: a scenario as SUMO files that ``sumo-gui`` opens.

The scenario is set up as a run starts (the ego, the actors and the initial background traffic
inserted by SUMO), and what SUMO then holds is written as a routes file: one ``<vehicle>`` per
vehicle with its type, route, lane, position, speed and desired speed. Beside it, copies of the
network and the vehicle types and a ``.sumocfg`` naming them with relative paths (the folder can
be moved). SUMO's own models drive every vehicle there, the ego included (as in ``reactive``
mode); the scripted manoeuvres (the cut-in), the driver and the background inflow are coop-sim's
and are not in the files: for a whole run as it happened, use ``--sumo-output fcd``.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

from coop_sim.scenario import loader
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
    shutil.copyfile(sc.network.net_file, net)
    shutil.copyfile(VTYPES_FILE, out / VTYPES_FILE.name)
    routes = out / f"{sc.name}.rou.xml"
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<!-- {sc.name} (seed {sc.seed}) exported by coop-sim export-sumocfg: the vehicles as a run starts; SUMO drives all of them,",
        "     the scripted manoeuvres, the driver and the background inflow of coop-sim are not included -->",
        "<routes>",
    ]
    for v in vehicles:
        attrs = " ".join(f"{k}={quoteattr(str(v[k]))}" for k in ("id", "type", "departLane", "departPos", "departSpeed"))
        lines.append(f'    <vehicle {attrs} depart="0.00">')
        lines.append(f"        <route edges={quoteattr(' '.join(v['edges']))}/>")
        lines.append(f'        <param key="coop_sim.desired_speed_mps" value={quoteattr(v["maxSpeed"])}/>')
        lines.append("    </vehicle>")
    lines.append("</routes>")
    routes.write_text("\n".join(lines) + "\n")
    cfg = out / f"{sc.name}.sumocfg"
    cfg.write_text(
        f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- {sc.name}: {sc.description} -->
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
"""
    )
    return cfg
