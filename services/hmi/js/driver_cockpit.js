// The ego's cockpit in the driver's world view: bonnet, dashboard, A-pillars and mirrors placed
// from the display set-up's eye point (display.eye_m, the ego frame of coop_sim/human/display.py),
// and the instrument display a car shows ahead of the driver as a head-up image: speed, the
// indicators, the automation's state and the button's feedback (a light, and the selected
// vehicle's outline with its name).
//
// The cockpit is geometry in the world like any other: the cameras (driver_view.js) stay the
// display model's, so a panel pixel is still exactly the selection's gaze ray; where the bonnet or
// a pillar covers a vehicle, the driver could not see it either.
import * as THREE from "three";
import { BANNER_S } from "./state.js";
import { addGeometry, buildModels, finish, modelOf, parts } from "./driver_models.js";
import { blinkLit } from "./driver_fleet.js";
import { DRAW_ORDER } from "./driver_order.js";

const EGO_PAINT = 0x1f3a5f, INTERIOR = 0x1a1b1e, PILLAR = 0x232427, MIRROR_GLASS = 0x8da2b8;
// the head-up image: 2.6 m ahead of the eye, 5 degrees below its line of sight, 0.75 m wide
export const HUD = Object.freeze({ ahead_m: 2.6, down_deg: 5, width_m: 0.75, px: [512, 160] });
const FEEDBACK_LIGHT = Object.freeze({ selected: "#27d846", cancelled: "#f0b400" }); // any other reason: red
const LIGHT_IDLE = "#3a3f46", LIGHT_REFUSED = "#ff3b30", IND_ON = "#22e05a", IND_OFF = "rgba(255,255,255,0.16)";
const BEHAVIOURS = Object.freeze({ keep: "keeping lane", left: "changing left", right: "changing right" });

// ego-frame point (a forward, b left, c up) -> the cockpit group's frame (x right, y up, z backwards)
const local = ([a, b, c]) => new THREE.Vector3(-b, c, -a);

function beam(p0, p1, thick, material) {
  const a = local(p0), b = local(p1), len = a.distanceTo(b);
  const m = new THREE.Mesh(new THREE.BoxGeometry(thick, thick * 0.8, len), material);
  m.position.copy(a).add(b).multiplyScalar(0.5);
  m.lookAt(b); // built before the group moves: its frame is the world's
  return m;
}

function box(center, size, material) {
  const m = new THREE.Mesh(new THREE.BoxGeometry(size[1], size[2], size[0]), material);
  m.position.copy(local(center));
  return m;
}

export function createCockpit(scene3, display, egoSize = { length_m: 4.8, width_m: 1.9 }) {
  const group = new THREE.Group();
  group.renderOrder = DRAW_ORDER.cockpit;
  scene3.add(group);
  const [ea, eb, ec] = display.eye_m;
  const L = egoSize.length_m, W = egoSize.width_m;
  const paint = new THREE.MeshLambertMaterial({ color: EGO_PAINT });
  const dark = new THREE.MeshLambertMaterial({ color: INTERIOR });
  const pillar = new THREE.MeshLambertMaterial({ color: PILLAR });
  const glass = new THREE.MeshBasicMaterial({ color: MIRROR_GLASS, fog: false });
  const cowlA = ea + 0.85, cowlC = ec - 0.2;
  // the bonnet: a side profile from the windscreen's base to the front, across the ego's width
  const profile = [[-cowlA, cowlC], [-cowlA, 0.45], [-(L / 2), 0.45], [-(L / 2), ec - 0.5], [-(L / 2 - 0.25), ec - 0.43], [-(cowlA + 0.5), cowlC - 0.07]];
  const shape = new THREE.Shape(profile.map(([z, y]) => new THREE.Vector2(z, y)));
  const bonnet = new THREE.Mesh(new THREE.ExtrudeGeometry(shape, { depth: W - 0.06, bevelEnabled: false }).rotateY(-Math.PI / 2).translate((W - 0.06) / 2, 0, 0), paint);
  group.add(bonnet);
  group.add(box([ea + 0.6, 0, cowlC - 0.06], [0.55, W - 0.15, 0.12], dark)); // the dashboard's top
  // A-pillars from the windscreen's base corners to the roof, the roof's front edge between them
  for (const side of [-1, 1]) {
    group.add(beam([cowlA, side * (W / 2 - 0.08), cowlC], [ea + 0.12, side * (W / 2 - 0.16), ec + 0.32], 0.075, pillar));
  }
  group.add(beam([ea + 0.12, W / 2 - 0.16, ec + 0.32], [ea + 0.12, -(W / 2 - 0.16), ec + 0.32], 0.12, pillar));
  // mirrors: the interior one at the car's centre line, a wing mirror outside each A-pillar's base
  group.add(box([ea + 0.62, 0, ec + 0.15], [0.05, 0.27, 0.08], dark));
  group.add(box([ea + 0.595, 0, ec + 0.15], [0.005, 0.25, 0.065], glass));
  group.add(beam([ea + 0.63, 0, ec + 0.19], [ea + 0.55, 0, ec + 0.32], 0.025, dark));
  for (const side of [-1, 1]) {
    const b = side * (W / 2 + 0.13);
    group.add(box([cowlA - 0.05, b, cowlC - 0.02], [0.11, 0.22, 0.15], paint));
    group.add(box([cowlA - 0.11, b, cowlC - 0.02], [0.005, 0.19, 0.12], glass));
    group.add(box([cowlA - 0.02, side * (W / 2 + 0.01), cowlC - 0.05], [0.06, 0.06, 0.05], paint));
  }
  // the head-up image
  const canvas = document.createElement("canvas");
  [canvas.width, canvas.height] = HUD.px;
  const texture = new THREE.CanvasTexture(canvas);
  const hudH = (HUD.width_m * HUD.px[1]) / HUD.px[0];
  const hud = new THREE.Mesh(new THREE.PlaneGeometry(HUD.width_m, hudH),
    new THREE.MeshBasicMaterial({ map: texture, transparent: true, depthTest: false, depthWrite: false, fog: false }));
  hud.name = "hud";
  const hudC = ec - HUD.ahead_m * Math.tan((HUD.down_deg * Math.PI) / 180);
  hud.position.copy(local([ea + HUD.ahead_m, eb, hudC]));
  hud.rotation.x = -Math.atan2(ec - hudC, HUD.ahead_m); // tilted to face the eye
  // drawn last of all: a group of its own (three.js orders by the nearest group's renderOrder first)
  const hudLayer = new THREE.Group();
  hudLayer.renderOrder = DRAW_ORDER.hud;
  hudLayer.add(hud);
  group.add(hudLayer);
  // all but the head-up image merged into one mesh, lit by baked vertex colours (one draw call,
  // drawn first: what it covers is never shaded), its parts nearest the eye first (the mirrors'
  // glass before their housings, the pillars and the dashboard before the bonnet they hide: drawn
  // in the order built, the bonnet first, 40 % of the cockpit's fragments were shaded twice)
  const merged = parts();
  for (const m of group.children.filter((c) => c !== hudLayer).reverse()) {
    m.updateMatrix();
    addGeometry(merged, m.geometry.clone().applyMatrix4(m.matrix), new THREE.Color(m.material.color).toArray());
    group.remove(m);
  }
  const body = new THREE.Mesh(finish(merged), new THREE.MeshBasicMaterial({ vertexColors: true }));
  body.renderOrder = DRAW_ORDER.cockpit;
  body.name = "cockpit";
  group.add(body);
  group.updateMatrixWorld(true);

  const silhouettes = Object.fromEntries(Object.entries(buildModels()).map(([k, m]) => [k, { profile: m.silhouette, shape: m.shape }]));
  // places on the head-up image (canvas pixels): where each reading is, for tests and tools
  const SPOTS = Object.freeze({ indicator_left: [62, 58], indicator_right: [450, 58], speed: [256, 56], light: [40, 130], outline: [400, 130] });
  let key = "";
  const shown = { speed_kmh: null, indicator_left: false, indicator_right: false, automation: "", light: "idle", feedback: null, outline: null };

  function arrow(g, x, y, dir, lit) {
    g.fillStyle = lit ? IND_ON : IND_OFF;
    g.beginPath();
    g.moveTo(x + dir * 34, y);
    g.lineTo(x - dir * 2, y - 30);
    g.lineTo(x - dir * 2, y - 12);
    g.lineTo(x - dir * 30, y - 12);
    g.lineTo(x - dir * 30, y + 12);
    g.lineTo(x - dir * 2, y + 12);
    g.lineTo(x - dir * 2, y + 30);
    g.closePath();
    g.fill();
  }

  function outline(g, model, cx, cy, colour) {
    const s = silhouettes[model];
    const span = s.shape.length_m, scale = Math.min(150 / span, 36 / s.shape.height_m);
    g.strokeStyle = colour;
    g.lineWidth = 3;
    g.beginPath();
    s.profile.forEach(([z, y], i) => {
      const x = cx + z * scale, yy = cy + 18 - y * scale; // front to the left: the vehicle drives left in the picture
      if (i === 0) g.moveTo(x, yy); else g.lineTo(x, yy);
    });
    g.closePath();
    g.stroke();
  }

  function paintHud(s) {
    const g = canvas.getContext("2d");
    g.clearRect(0, 0, canvas.width, canvas.height);
    g.fillStyle = "rgba(8,12,18,0.38)";
    g.beginPath();
    g.roundRect(4, 4, canvas.width - 8, canvas.height - 8, 22);
    g.fill();
    arrow(g, SPOTS.indicator_left[0], SPOTS.indicator_left[1], -1, s.indicator_left);
    arrow(g, SPOTS.indicator_right[0], SPOTS.indicator_right[1], 1, s.indicator_right);
    g.fillStyle = "#f4f7fa";
    g.textAlign = "center";
    g.textBaseline = "middle";
    g.font = "bold 72px sans-serif";
    g.fillText(String(s.speed_kmh), SPOTS.speed[0], SPOTS.speed[1]);
    g.font = "20px sans-serif";
    g.fillText("km/h", SPOTS.speed[0] + 120, SPOTS.speed[1] + 22);
    const colour = s.light === "idle" ? LIGHT_IDLE : FEEDBACK_LIGHT[s.light] ?? LIGHT_REFUSED;
    g.fillStyle = colour;
    g.beginPath();
    g.arc(SPOTS.light[0], SPOTS.light[1], 16, 0, 2 * Math.PI);
    g.fill();
    g.textAlign = "left";
    g.font = "22px sans-serif";
    g.fillStyle = "#dfe8f0";
    g.fillText(s.automation, 68, SPOTS.light[1]);
    if (s.outline) {
      outline(g, s.outline.model, SPOTS.outline[0], SPOTS.outline[1] - 6, colour);
      g.font = "16px sans-serif";
      g.textAlign = "center";
      g.fillText(s.outline.name, SPOTS.outline[0], SPOTS.outline[1] + 20);
    }
    texture.needsUpdate = true;
  }

  // Place the cockpit at the ego and refresh what it shows. `ego`, `mode`: the scene's; `t_s` the
  // simulation time now (the indicators' flashing); `feedback` the press feedback last received;
  // `vtypeOf(id)` the type of a vehicle seen.
  function update({ ego, mode, t_s, feedback, vtypeOf }) {
    if (!ego) return;
    group.position.set(-ego.d_m, 0, 0);
    group.rotation.set(0, ego.yaw_rad, 0);
    const recent = feedback && t_s - feedback.t_s <= BANNER_S + 1e-9 && t_s + 1e-9 >= feedback.t_s ? feedback : null;
    const lit = blinkLit(t_s);
    const s = {
      speed_kmh: Math.round(Math.max(0, ego.speed_mps) * 3.6),
      indicator_left: !!ego.indicator_left && lit,
      indicator_right: !!ego.indicator_right && lit,
      automation: mode === "reactive" ? "SUMO's driver" : `AUTO  ${BEHAVIOURS[ego.behaviour] ?? ego.behaviour ?? ""}`,
      light: recent ? recent.reason : "idle",
      feedback: recent ? recent.reason : null,
      outline: null,
    };
    if (recent && recent.selected) {
      const vtype = vtypeOf(recent.selected) ?? "car";
      s.outline = { id: recent.selected, vtype, model: modelOf(vtype, 0), name: vtype.replace("_", " ") };
    }
    Object.assign(shown, s);
    const k = JSON.stringify(s);
    if (k !== key) { key = k; paintHud(s); }
  }

  // The world point of a reading on the head-up image (SPOTS), for projecting it on a panel.
  function spotWorld(name) {
    const [u, v] = SPOTS[name];
    group.updateMatrixWorld(true);
    return new THREE.Vector3((u / HUD.px[0] - 0.5) * HUD.width_m, (0.5 - v / HUD.px[1]) * hudH, 0).applyMatrix4(hud.matrixWorld);
  }

  return { group, update, shown, spotWorld, spots: Object.keys(SPOTS) };
}
