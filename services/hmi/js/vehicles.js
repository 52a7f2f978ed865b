// Vehicles (layers 2 and 4): the perceived vehicles, driver-selected ones red, a red arrow on the
// side of each predicted lane change; and the ego from behind with its brake lights and indicators.
// All vehicles, the ego among them, are instances of four meshes (bodies, cabins, lamps, prediction
// arrows): one draw call per part for all of them, so 50 vehicles cost about what one does.
import * as THREE from "three";
import { COLORS, HEIGHT_M } from "./state.js";
import { basic, instanced, lambert } from "./three_setup.js";

const MAX_VEHICLES = 256;
// the prediction arrow: upright beside the vehicle, facing the camera behind, pointing to +x
// (outwards on the right side; mirrored for the left)
export const ARROW = Object.freeze({ length_m: 2.4, half_height_m: 0.75 });

export function arrowGeometry() {
  const s = new THREE.Shape(), L = ARROW.length_m, H = ARROW.half_height_m;
  s.moveTo(0, -0.3); s.lineTo(L * 0.55, -0.3); s.lineTo(L * 0.55, -H); s.lineTo(L, 0); s.lineTo(L * 0.55, H); s.lineTo(L * 0.55, 0.3); s.lineTo(0, 0.3);
  s.closePath();
  return new THREE.ShapeGeometry(s);
}

// Body, cabin and lamp boxes of a vehicle in its own frame (x right, y up, z backwards), centre at the origin.
function parts(vtype, length, width, isEgo) {
  const h = HEIGHT_M[isEgo ? "ego" : vtype] ?? HEIGHT_M.other;
  if (vtype === "truck") {
    return {
      body: { p: [0, h * 0.85 / 2 + 0.4, 0.6], s: [width, h * 0.85, length - 1.2] },
      cabin: { p: [0, h * 0.35 + 0.2, -length / 2 + 1.1], s: [width * 0.98, h * 0.7, 2.2] },
      lampY: 0.9, h,
    };
  }
  return {
    body: { p: [0, h * 0.3, 0], s: [width, h * 0.6, length] },
    cabin: { p: [0, h * 0.8, length * 0.05], s: [width * 0.85, h * 0.4, length * 0.5] },
    lampY: h * 0.42, h,
  };
}

// The lamps of a vehicle in its own frame: two brake lamps; the ego also a centre brake lamp and
// indicators (rear, mirror, front) on each side.
function lampParts(e, p, isEgo) {
  const rear = e.length_m / 2 + 0.03, w = e.width_m;
  const out = {
    brake: [
      { p: [-(w / 2 - 0.3), p.lampY, rear], s: [0.35, 0.18, 0.06] },
      { p: [w / 2 - 0.3, p.lampY, rear], s: [0.35, 0.18, 0.06] },
    ],
  };
  if (isEgo) {
    out.brake.push({ p: [0, p.h * 0.98, e.length_m * 0.3 + 0.02], s: [0.5, 0.08, 0.06] });
    for (const [side, sx] of [["left", -1], ["right", 1]]) {
      out[side] = [
        { p: [sx * (w / 2 - 0.12), p.lampY + 0.22, rear + 0.01], s: [0.3, 0.2, 0.08] },
        { p: [sx * ((w * 0.85) / 2 + 0.25), p.h * 0.72, -e.length_m * 0.12], s: [0.08, 0.16, 0.3] },
        { p: [sx * (w / 2 - 0.15), p.lampY, -rear], s: [0.3, 0.16, 0.08] },
      ];
    }
  }
  return out;
}

// The fleet in `scene3`: draw(msg, state) redraws it (the ego's indicators as state.indicatorLit
// says, so the ego layer draws first); project() and nameOf() answer about what was drawn.
// options.ego = false leaves the ego out (the driver view sits inside it).
export function createVehicles(scene3, shared, options = {}) {
  const withEgo = options.ego !== false;
  const dummy = new THREE.Object3D();
  const tmpColor = new THREE.Color();
  const fleet = {
    bodies: instanced(shared.unitBox, lambert(0xffffff), MAX_VEHICLES, scene3),
    cabins: instanced(shared.unitBox, lambert(0x3a4d63), MAX_VEHICLES, scene3),
    lamps: instanced(shared.unitBox, basic(0xffffff), 2 * MAX_VEHICLES + 16, scene3),
    arrows: instanced(arrowGeometry(), basic(COLORS.arrow, { side: THREE.DoubleSide }), MAX_VEHICLES, scene3),
  };
  const drawn = new Map(); // id -> where its parts are (for project())
  const knownTypes = new Map(); // vehicle id -> vtype, of every vehicle seen (names in feedback messages)
  const partMatrix = new THREE.Matrix4(), partPos = new THREE.Vector3(), partScale = new THREE.Vector3(), noRotation = new THREE.Quaternion();

  function setPart(mesh, i, x, z, yaw, part) {
    dummy.position.set(x, 0, z);
    dummy.rotation.set(0, yaw, 0);
    dummy.updateMatrix();
    partMatrix.compose(partPos.fromArray(part.p), noRotation, partScale.fromArray(part.s));
    mesh.setMatrixAt(i, partMatrix.premultiply(dummy.matrix));
  }

  // All vehicles, the ego last, as instances of the fleet's meshes.
  function draw(msg, state) {
    const egoS = msg.ego.s_m;
    const layers = state.layers !== "off"; // off: no prediction arrows and no selection (a study's layers factor)
    const list = msg.vehicles.slice(0, MAX_VEHICLES - 1);
    const egoEntry = { ...msg.ego, id: "ego", vtype: "ego", selected: false, predicted: null };
    state.vehicles = {};
    drawn.clear();
    let nl = 0, na = 0;
    for (const [i, e] of (withEgo ? [...list, egoEntry] : list).entries()) {
      const isEgo = e === egoEntry;
      const x = -e.d_m, z = -(e.s_m - egoS), yaw = e.yaw_rad; // yaw CCW from +s is a +y rotation here
      const p = parts(e.vtype, e.length_m, e.width_m, isEgo);
      setPart(fleet.bodies, i, x, z, yaw, p.body);
      setPart(fleet.cabins, i, x, z, yaw, p.cabin);
      fleet.bodies.setColorAt(i, tmpColor.setHex(isEgo ? COLORS.ego : e.selected && layers ? COLORS.selected : (COLORS[e.vtype] ?? COLORS.other)));
      const lamps = lampParts(e, p, isEgo);
      const lampsOn = [[lamps.brake, e.brake_light, COLORS.brakeOn, COLORS.brakeOff]];
      if (isEgo) {
        lampsOn.push([lamps.left, state.indicatorLit.left, COLORS.indOn, COLORS.indOff], [lamps.right, state.indicatorLit.right, COLORS.indOn, COLORS.indOff]);
      }
      for (const [group, on, onColor, offColor] of lampsOn) {
        for (const part of group) {
          setPart(fleet.lamps, nl, x, z, yaw, part);
          fleet.lamps.setColorAt(nl++, tmpColor.setHex(on ? onColor : offColor));
        }
      }
      const v = { x, z, yaw, p, e, lamps, arrow: null };
      if (layers && (e.predicted === "left" || e.predicted === "right")) {
        const sx = e.predicted === "left" ? -1 : 1;
        v.arrow = { p: [sx * (e.width_m / 2 + 0.25), Math.max(1.0, p.h * 0.6), 0], s: [sx, 1, 1] };
        setPart(fleet.arrows, na++, x, z, yaw, v.arrow);
      }
      drawn.set(e.id, v);
      if (!isEgo) {
        knownTypes.set(e.id, e.vtype);
        state.vehicles[e.id] = { vtype: e.vtype, selected: layers && e.selected, predicted: layers ? e.predicted : null, p_change_left: e.p_change_left, p_change_right: e.p_change_right };
      }
    }
    fleet.bodies.count = fleet.cabins.count = list.length + (withEgo ? 1 : 0);
    fleet.lamps.count = nl;
    fleet.arrows.count = na;
    for (const m of Object.values(fleet)) {
      m.instanceMatrix.needsUpdate = true;
      if (m.instanceColor) m.instanceColor.needsUpdate = true;
    }
  }

  // Screen-space box (CSS pixels) of a part of a vehicle ("body", its "rear" face, "arrow", "brake";
  // the ego also "indicator_left", "indicator_right") as `camera` shows it on `canvas`, or null if it
  // is not drawn: for tests and tools.
  function project(id, part, camera, canvas) {
    const v = drawn.get(id);
    if (!v) return null;
    const lamp = { brake: v.lamps.brake?.[0], indicator_left: v.lamps.left?.[0], indicator_right: v.lamps.right?.[0] }[part];
    const geo = part === "arrow" ? v.arrow : part === "body" || part === "rear" ? v.p.body : lamp;
    if (!geo) return null;
    dummy.position.set(v.x, 0, v.z);
    dummy.rotation.set(0, v.yaw, 0);
    dummy.updateMatrix();
    const corners = [];
    if (part === "arrow") {
      const sx = geo.s[0];
      for (const [ax, ay] of [[0, -ARROW.half_height_m], [0, ARROW.half_height_m], [ARROW.length_m, -ARROW.half_height_m], [ARROW.length_m, ARROW.half_height_m]]) {
        corners.push(new THREE.Vector3(geo.p[0] + sx * ax, geo.p[1] + ay, geo.p[2]).applyMatrix4(dummy.matrix));
      }
    } else {
      for (const dx of [-0.5, 0.5]) for (const dy of [-0.5, 0.5]) for (const dz of part === "rear" ? [0.5] : [-0.5, 0.5]) {
        corners.push(new THREE.Vector3(geo.p[0] + dx * geo.s[0], geo.p[1] + dy * geo.s[1], geo.p[2] + dz * geo.s[2]).applyMatrix4(dummy.matrix));
      }
    }
    const rect = canvas.getBoundingClientRect();
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const c of corners) {
      const q = c.project(camera);
      const sx = rect.left + ((q.x + 1) / 2) * rect.width, sy = rect.top + ((1 - q.y) / 2) * rect.height;
      x0 = Math.min(x0, sx); x1 = Math.max(x1, sx); y0 = Math.min(y0, sy); y1 = Math.max(y1, sy);
    }
    return { x: x0, y: y0, width: x1 - x0, height: y1 - y0 };
  }

  // What the driver is told a vehicle is: "the sports car", "car c3", or its id if never seen.
  function nameOf(id) {
    const vtype = knownTypes.get(id);
    if (!vtype) return id;
    const kind = vtype.replace("_", " ");
    return id === vtype ? `the ${kind}` : `${kind} ${id}`;
  }

  // Learn the types of all vehicles in `frames` (a replay's), so feedback names them before they are drawn.
  function learnTypes(frames) {
    for (const f of frames) for (const v of f.vehicles) knownTypes.set(v.id, v.vtype);
  }

  return { fleet, draw, project, nameOf, learnTypes };
}
