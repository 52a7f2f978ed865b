// The vehicles of the driver's world view: each perceived vehicle as its type's model
// (driver_models.js) in a paint drawn from its id, wheels turned by the distance it drove, lamps
// as emissive surfaces (brake lights and indicators as SUMO signals them, headlights and daytime
// lights on), a soft shadow under it. A selected vehicle is painted the GUI's selection red only
// when the driver view shows the GUI's layers (driver_layers.js); the paper shows them on the GUI
// screen, not in the driver's world.
//
// Instanced: one draw call per model (body, trailer, wheels and lamps in one geometry, see
// driver_models.vehicleGeometry) and one for all shadows, whatever the number of vehicles.
import * as THREE from "three";
import { buildModels, hash, modelOf, PAINTS, vehicleGeometry, vehicleMaterial, TYPE_SHAPES } from "./driver_models.js";
import { DRAW_ORDER } from "./driver_order.js";
import { instanced } from "./three_setup.js";
import { COLORS as GUI_COLORS } from "./state.js";

const MAX_VEHICLES = 256;
export const BLINK_HZ = 1.5; // indicators flash 90 times a minute (UN ECE R48: 90 +- 30 per minute), lit half of each period
const SHADOWS_WITHIN_M = 120; // beyond, a shadow is a line of a few pixels under the car
const LAMP = Object.freeze({
  brakeOn: 0xff1010, brakeOff: 0x5a0d0d, indOn: 0xffa200, indOff: 0x4d3511, head: 0xfff4d6,
});

// Whether an indicator that is on is lit at simulation time t_s (phase: a fraction of the period,
// each vehicle's own: indicators of different cars do not flash together).
export function blinkLit(t_s, phase = 0) {
  const x = t_s * BLINK_HZ + phase;
  return x - Math.floor(x) < 0.5;
}

function shadowTexture() {
  const c = document.createElement("canvas");
  c.width = c.height = 64;
  const g = c.getContext("2d");
  const grad = g.createRadialGradient(32, 32, 4, 32, 32, 32);
  grad.addColorStop(0, "rgba(0,0,0,0.55)");
  grad.addColorStop(0.6, "rgba(0,0,0,0.4)");
  grad.addColorStop(1, "rgba(0,0,0,0)");
  g.fillStyle = grad;
  g.fillRect(0, 0, 64, 64);
  return new THREE.CanvasTexture(c);
}

export function createFleet(scene3, shared) {
  const models = buildModels();
  const group = new THREE.Group();
  group.renderOrder = DRAW_ORDER.vehicles;
  scene3.add(group);
  const material = vehicleMaterial(LAMP);
  const meshes = {};
  for (const [name, m] of Object.entries(models)) {
    const g = vehicleGeometry(m);
    for (const [attr, n] of [["running", 4], ["trailerPaint", 3]]) {
      g.setAttribute(attr, new THREE.InstancedBufferAttribute(new Float32Array(n * MAX_VEHICLES), n).setUsage(THREE.DynamicDrawUsage));
    }
    meshes[name] = instanced(g, material, MAX_VEHICLES, group);
    meshes[name].name = `vehicles-${name}`;
  }
  const shadows = instanced(shared.unitPlane, new THREE.MeshBasicMaterial({ map: shadowTexture(), transparent: true, depthWrite: false, polygonOffset: true, polygonOffsetFactor: -2, polygonOffsetUnits: -8 }), MAX_VEHICLES, group);
  shadows.name = "shadows";
  const drawn = new Map(); // id -> { model, paint, ... }
  const blinkers = []; // [model, instance, phase, left on, right on] of every vehicle indicating
  const m4 = new THREE.Matrix4(), local = new THREE.Matrix4(), scaled = new THREE.Matrix4();
  const v3 = new THREE.Vector3(), s3 = new THREE.Vector3(), noRot = new THREE.Quaternion(), color = new THREE.Color();
  let lastT = null;

  // Redraw from a scene message (positions, signals, which vehicles); `layers`: the selected
  // vehicles in the GUI's selection red (the driver view showing the GUI's layers).
  function draw(msg, state, layers = false) {
    const egoS = msg.ego.s_m;
    const list = msg.vehicles.slice(0, MAX_VEHICLES);
    const counts = Object.fromEntries(Object.keys(models).map((k) => [k, 0]));
    let ns = 0;
    drawn.clear();
    blinkers.length = 0;
    state.vehicles = {};
    for (const e of list) {
      const name = modelOf(e.vtype, e.length_m), model = models[name], shape = model.shape;
      const h = hash(e.id), palette = PAINTS[name];
      m4.makeRotationY(e.yaw_rad).setPosition(-e.d_m, 0, -(e.s_m - egoS)); // yaw CCW from +s is a +y rotation here
      // the model scaled to the vehicle's footprint (its height the type's)
      scaled.makeScale(e.width_m / shape.width_m, 1, e.length_m / shape.length_m).premultiply(m4);
      const i = counts[name]++, mesh = meshes[name], attrs = mesh.geometry.attributes;
      mesh.setMatrixAt(i, scaled);
      const paintHex = layers && e.selected ? GUI_COLORS.selected : palette[h % palette.length];
      mesh.setColorAt(i, color.setHex(paintHex));
      color.setHex(PAINTS.trailer[(h >>> 8) % PAINTS.trailer.length]);
      attrs.trailerPaint.setXYZ(i, color.r, color.g, color.b);
      // wheels rolled by the distance along the road (s / r), the lamps as SUMO signals them
      const r = model.axles[0][1], phase = (h % 1000) / 1000;
      attrs.running.setXYZW(i, -(e.s_m / r) % (2 * Math.PI), e.brake_light ? 1 : 0, 0, 0);
      if (e.indicator_left || e.indicator_right) blinkers.push([name, i, phase, !!e.indicator_left, !!e.indicator_right]);
      // the soft shadow: a blurred patch a little larger than the footprint, shifted away from the sun
      if (ns < MAX_VEHICLES && Math.abs(e.s_m - egoS) < SHADOWS_WITHIN_M) {
        local.compose(v3.set(0.25, 0.04, -0.15), noRot, s3.set(e.width_m + 0.7, 1, e.length_m + 0.9));
        shadows.setMatrixAt(ns++, local.premultiply(m4));
      }
      drawn.set(e.id, { model: name, paint: paintHex });
      state.vehicles[e.id] = {
        vtype: e.vtype, model: name, paint: paintHex, selected: e.selected, predicted: e.predicted,
        p_change_left: e.p_change_left, p_change_right: e.p_change_right,
        brake_light: e.brake_light, indicator_left: !!e.indicator_left, indicator_right: !!e.indicator_right,
      };
    }
    for (const [name, m] of Object.entries(meshes)) {
      m.count = counts[name];
      m.visible = m.count > 0; // no draw call for a type not in view
      m.instanceMatrix.needsUpdate = true;
      if (m.instanceColor) m.instanceColor.needsUpdate = true;
      m.geometry.attributes.running.needsUpdate = m.geometry.attributes.trailerPaint.needsUpdate = true;
    }
    shadows.count = ns;
    shadows.visible = ns > 0;
    shadows.instanceMatrix.needsUpdate = true;
    lastT = null;
  }

  // Once a frame: the indicators' flashing at simulation time t_s.
  function tick(t_s) {
    if (!blinkers.length) return;
    const key = blinkers.map(([, , p]) => blinkLit(t_s, p)).join();
    if (key === lastT) return;
    lastT = key;
    const touched = new Set();
    for (const [name, i, p, left, right] of blinkers) {
      const lit = blinkLit(t_s, p) ? 1 : 0, run = meshes[name].geometry.attributes.running;
      run.setZ(i, left ? lit : 0);
      run.setW(i, right ? lit : 0);
      touched.add(run);
    }
    for (const run of touched) run.needsUpdate = true;
  }

  // The model and paint a vehicle is drawn with, for tests and tools (null: not drawn).
  const info = (id) => (drawn.has(id) ? { model: drawn.get(id).model, paint: drawn.get(id).paint } : null);

  // The height of a vehicle's model (m), for tools that aim at its body.
  const heightOf = (vtype, length_m) => TYPE_SHAPES[modelOf(vtype, length_m)].height_m;

  return { group, draw, tick, info, heightOf };
}
