// coop-sim driver HMI: the paper's four layers drawn from coop.scene/1 messages with three.js.
//   (1) road and lane marks, the ego's lane tinted; (2) the ego from behind with brake lights and
//   indicators; (3) the planned trajectory as an arrow on the road; (4) the perceived vehicles, a red
//   arrow on the side of each predicted lane change, driver-selected vehicles red.
// Live: scenes, press feedback and presence over the HMI service's WebSocket (/ws). Replay: the
// run's scenes from /api/replay on a timeline. The page draws what the messages say; it computes
// no belief of its own. Page state for tests and tools: window.hmi.
//
// Frames: scene positions are road coordinates (s along the road, d to the left). three.js here:
// x = -d (right is +x), y up, z = -(s - s_ego) (forward is -z); the ego sits at the origin.
import * as THREE from "three";

const COLORS = {
  car: 0xc8c8c8, sports_car: 0xffc800, truck: 0x7c7c7c, van: 0xf4f4f4, other: 0xb0b0b0,
  ego: 0x1e90ff, selected: 0xe01010, arrow: 0xff1010, plan: 0x00e0a0,
  asphalt: 0x3b3d40, egoLane: 0x5b6675, mark: 0xf2f2f2, grass: 0x56734a,
  brakeOn: 0xff1a1a, brakeOff: 0x4a1010, indOn: 0xffa000, indOff: 0x3a2a10,
};
const HEIGHT_M = { car: 1.45, sports_car: 1.25, truck: 3.8, van: 2.4, ego: 1.45, other: 1.5 };
const DASH_M = 6, GAP_M = 12, MARK_W_M = 0.15;
const BLINK_PERIOD_S = 0.6; // indicator lamp: lit for the first half of each period of simulation time
const BANNER_S = 2.5;
const CAMERA = { height_m: 5.5, behind_m: 20.0, look_ahead_m: 45.0, fov_deg: 30 };
const REASONS = {
  "no valid gaze": "no valid gaze samples around the press (did the eye tracker lose your eyes?)",
  "nothing near the gaze": "no vehicle near where you looked",
  ambiguous: "two vehicles were about equally close to your gaze: look at one and press again",
  "same lane": "that vehicle is in your lane: there is no lane change to predict",
};

const state = {
  mode: null, scenario: null, drivingMode: null, t_s: null, seq: null,
  scenesReceived: 0, scenesDrawn: 0, framesRendered: 0, fps: 0,
  latencies_ms: [], serviceLatencies_ms: [], feedback: [], lastFeedback: null, banner: null,
  soundsPlayed: 0, soundsBlocked: 0, audioState: "none",
  bridgeOnline: null, cosimOnline: null, wsConnected: false, service: null,
  ego: null, vehicles: {}, plan: null, indicatorLit: { left: false, right: false },
  replay: null, playing: false, error: null, ready: false, renderScale: 1, timing: { scene_ms: 0, render_ms: 0 },
};

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------- three.js set-up
function softwareRenderer() {
  const gl = document.createElement("canvas").getContext("webgl2");
  if (!gl) return false;
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  gl.getExtension("WEBGL_lose_context")?.loseContext();
  return /swiftshader|llvmpipe|software/i.test(name);
}

let renderer;
try {
  // multisampling only on a GPU: a software renderer spends most of its time on it
  const aa = new URLSearchParams(location.search).get("aa");
  state.softwareGl = softwareRenderer();
  renderer = new THREE.WebGLRenderer({ antialias: aa === null ? !state.softwareGl : aa === "1", stencil: false, alpha: false });
} catch (err) {
  fail(`WebGL is not available in this browser (${err.message}); the HMI needs WebGL.`);
  throw err;
}
// Render resolution: adapted to hold MIN_FPS (software WebGL, e.g. headless Chromium's SwiftShader,
// is bound by pixels shaded); ?render_scale=R fixes it to R x the device pixel ratio.
const MIN_FPS = 30, RESOLUTION = { max: Math.min(window.devicePixelRatio || 1, 2), min: 0.4, fixed: null };
{
  const fixed = Number(new URLSearchParams(location.search).get("render_scale"));
  if (fixed > 0) RESOLUTION.fixed = fixed * (window.devicePixelRatio || 1);
}
renderer.setPixelRatio(RESOLUTION.fixed ?? RESOLUTION.max);
$("view").appendChild(renderer.domElement);
const scene3 = new THREE.Scene();
const SKY = new THREE.Color(0x8fb0cf), GRASS = new THREE.Color(COLORS.grass);
renderer.autoClear = false; // sky and grass are two scissored clears (see drawBackdrop), not shaded pixels
scene3.fog = new THREE.Fog(COLORS.grass, 200, 330); // the far road fades into the grass
const camera = new THREE.PerspectiveCamera(CAMERA.fov_deg, 1, 0.5, 600);
scene3.add(new THREE.HemisphereLight(0xdfefff, 0x445533, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(-30, 60, 20);
scene3.add(sun);

function resize() {
  const w = window.innerWidth, h = window.innerHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = `${w}px`;
  renderer.domElement.style.height = `${h}px`;
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener("resize", resize);
resize();

const unitPlane = new THREE.PlaneGeometry(1, 1).rotateX(-Math.PI / 2); // a 1 x 1 m patch on the road, scaled per use
const unitBox = new THREE.BoxGeometry(1, 1, 1);
const basic = (color, extra = {}) => new THREE.MeshBasicMaterial({ color, ...extra });
const lambert = (color) => new THREE.MeshLambertMaterial({ color });

// The backdrop: sky above the horizon, grass below, as two clears of the frame (a clear costs far
// less than shading a ground plane, which matters for software WebGL).
const horizon = new THREE.Vector3();
function drawBackdrop() {
  const size = renderer.getDrawingBufferSize(new THREE.Vector2());
  horizon.set(camera.position.x, 0, camera.position.z - camera.far).project(camera);
  const y = Math.round(Math.min(1, Math.max(0, (horizon.y + 1) / 2)) * size.y); // rows from the bottom
  renderer.setScissorTest(true);
  for (const [color, y0, h] of [[SKY, y, size.y - y], [GRASS, 0, y]]) {
    if (h <= 0) continue;
    renderer.setScissor(0, y0 / renderer.getPixelRatio(), size.x / renderer.getPixelRatio(), h / renderer.getPixelRatio());
    renderer.setClearColor(color);
    renderer.clear(true, true, false);
  }
  renderer.setScissorTest(false);
}

// ---------------------------------------------------------------- layer 1: road and lane marks
// Lanes and marks are instanced (one draw call each): with software WebGL every draw call counts.
const road = new THREE.Group();
scene3.add(road);
const MAX_LANES = 16, MAX_MARKS = 800;
const lanePatches = new THREE.InstancedMesh(unitPlane, basic(0xffffff), MAX_LANES);
const marks = new THREE.InstancedMesh(unitPlane, basic(COLORS.mark), MAX_MARKS);
marks.position.y = 0.02;
for (const m of [lanePatches, marks]) {
  m.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  m.frustumCulled = false;
  m.count = 0;
  road.add(m);
}
let rampMesh = null, rampKey = "";
const patchMatrix = new THREE.Matrix4(), patchColor = new THREE.Color();

// a patch of the road from sFrom to sTo, centred at dCentre, `width` wide (ego at the origin)
function patchAt(mesh, i, sFrom, sTo, dCentre, width, egoS) {
  patchMatrix.makeScale(width, 1, Math.max(sTo - sFrom, 0.01)).setPosition(-dCentre, 0, -((sFrom + sTo) / 2 - egoS));
  mesh.setMatrixAt(i, patchMatrix);
}

// Where the boundary between lane k (right) and lane k+1 (left) is dashed (both exist) or solid.
function boundarySegments(a, b) {
  if (!a && !b) return [];
  if (!a || !b) { const l = a || b; return [{ from: l.start_s_m, to: l.end_s_m, dashed: false }]; }
  const lo = Math.max(a.start_s_m, b.start_s_m), hi = Math.min(a.end_s_m, b.end_s_m);
  if (lo >= hi) return [{ from: a.start_s_m, to: a.end_s_m, dashed: false }, { from: b.start_s_m, to: b.end_s_m, dashed: false }];
  const out = [{ from: lo, to: hi, dashed: true }];
  const from = Math.min(a.start_s_m, b.start_s_m), to = Math.max(a.end_s_m, b.end_s_m);
  if (from < lo) out.push({ from, to: lo, dashed: false });
  if (to > hi) out.push({ from: hi, to, dashed: false });
  return out;
}

function drawRoad(msg) {
  const r = msg.road, egoS = msg.ego.s_m, w = r.lane_width_m;
  const byLane = new Map(r.lanes.map((l) => [l.lane, l]));
  const lanes = r.lanes.slice(0, MAX_LANES);
  lanes.forEach((l, i) => {
    patchAt(lanePatches, i, l.start_s_m, l.end_s_m, l.centre_d_m, w, egoS);
    lanePatches.setColorAt(i, patchColor.setHex(l.lane === r.ego_lane ? COLORS.egoLane : COLORS.asphalt));
  });
  lanePatches.count = lanes.length;
  let n = 0;
  const ids = lanes.map((l) => l.lane);
  for (let k = Math.min(...ids) - 1; k <= Math.max(...ids); k++) {
    const d = (k + 0.5) * w;
    for (const seg of boundarySegments(byLane.get(k), byLane.get(k + 1))) {
      if (!seg.dashed) {
        if (n < MAX_MARKS) patchAt(marks, n++, seg.from, seg.to, d, MARK_W_M * 1.4, egoS);
        continue;
      }
      for (let s0 = Math.ceil(seg.from / (DASH_M + GAP_M)) * (DASH_M + GAP_M); s0 + DASH_M <= seg.to && n < MAX_MARKS; s0 += DASH_M + GAP_M) {
        patchAt(marks, n++, s0, s0 + DASH_M, d, MARK_W_M, egoS);
      }
    }
  }
  marks.count = n;
  for (const m of [lanePatches, marks]) m.instanceMatrix.needsUpdate = true;
  if (lanePatches.instanceColor) lanePatches.instanceColor.needsUpdate = true;
  drawRamp(r, egoS);
}

function drawRamp(r, egoS) {
  const key = JSON.stringify(r.ramp_sd_m || []);
  if (key !== rampKey) {
    if (rampMesh) { road.remove(rampMesh); rampMesh.geometry.dispose(); rampMesh = null; }
    rampKey = key;
    const pts = r.ramp_sd_m || [];
    if (pts.length > 1) {
      // a ribbon along the centre line, offset at each point along the mean of its segments' normals
      const half = r.lane_width_m / 2;
      const edge = pts.map(([s, d], i) => {
        const [s0, d0] = pts[Math.max(0, i - 1)], [s1, d1] = pts[Math.min(pts.length - 1, i + 1)];
        const l = Math.hypot(s1 - s0, d1 - d0);
        const ns = (-(d1 - d0) / l) * half, nd = ((s1 - s0) / l) * half; // left normal (s, d)
        return [[-(d - nd), -0.01, -(s - ns)], [-(d + nd), -0.01, -(s + ns)]]; // right, left edge in three.js
      });
      const pos = [];
      for (let i = 0; i < edge.length - 1; i++) {
        const [r0, l0] = edge[i], [r1, l1] = edge[i + 1];
        pos.push(...r0, ...l1, ...l0, ...r0, ...r1, ...l1);
      }
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
      g.computeVertexNormals();
      rampMesh = new THREE.Mesh(g, basic(COLORS.asphalt, { side: THREE.DoubleSide }));
      road.add(rampMesh);
    }
  }
  if (rampMesh) rampMesh.position.z = egoS;
}

// ---------------------------------------------------------------- vehicles (layers 2 and 4)
// All vehicles, the ego among them, are instances of four meshes (bodies, cabins, lamps, prediction
// arrows): one draw call per part for all of them, so 50 vehicles cost about what one does.
const MAX_VEHICLES = 256;
const dummy = new THREE.Object3D();
const tmpColor = new THREE.Color();

function instanced(geometry, material, count) {
  const m = new THREE.InstancedMesh(geometry, material, count);
  m.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  m.frustumCulled = false;
  m.count = 0;
  scene3.add(m);
  return m;
}

// the prediction arrow: upright beside the vehicle, facing the camera behind, pointing to +x
// (outwards on the right side; mirrored for the left)
const ARROW = { length_m: 2.4, half_height_m: 0.75 };
const arrowGeometry = (() => {
  const s = new THREE.Shape(), L = ARROW.length_m, H = ARROW.half_height_m;
  s.moveTo(0, -0.3); s.lineTo(L * 0.55, -0.3); s.lineTo(L * 0.55, -H); s.lineTo(L, 0); s.lineTo(L * 0.55, H); s.lineTo(L * 0.55, 0.3); s.lineTo(0, 0.3);
  s.closePath();
  return new THREE.ShapeGeometry(s);
})();

const fleet = {
  bodies: instanced(unitBox, lambert(0xffffff), MAX_VEHICLES),
  cabins: instanced(unitBox, lambert(0x3a4d63), MAX_VEHICLES),
  lamps: instanced(unitBox, basic(0xffffff), 2 * MAX_VEHICLES + 16),
  arrows: instanced(arrowGeometry, basic(COLORS.arrow, { side: THREE.DoubleSide }), MAX_VEHICLES),
};
const drawnVehicles = new Map(); // id -> where its parts are (for project())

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

const partMatrix = new THREE.Matrix4(), partPos = new THREE.Vector3(), partScale = new THREE.Vector3(), noRotation = new THREE.Quaternion();
function setPart(mesh, i, x, z, yaw, part) {
  dummy.position.set(x, 0, z);
  dummy.rotation.set(0, yaw, 0);
  dummy.updateMatrix();
  partMatrix.compose(partPos.fromArray(part.p), noRotation, partScale.fromArray(part.s));
  mesh.setMatrixAt(i, partMatrix.premultiply(dummy.matrix));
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

// All vehicles, the ego last, as instances of the fleet's meshes.
function drawVehicles(msg) {
  const egoS = msg.ego.s_m;
  const list = msg.vehicles.slice(0, MAX_VEHICLES - 1);
  const egoEntry = { ...msg.ego, id: "ego", vtype: "ego", selected: false, predicted: null };
  state.vehicles = {};
  drawnVehicles.clear();
  let nl = 0, na = 0;
  for (const [i, e] of [...list, egoEntry].entries()) {
    const isEgo = e === egoEntry;
    const x = -e.d_m, z = -(e.s_m - egoS), yaw = e.yaw_rad; // yaw CCW from +s is a +y rotation here
    const p = parts(e.vtype, e.length_m, e.width_m, isEgo);
    setPart(fleet.bodies, i, x, z, yaw, p.body);
    setPart(fleet.cabins, i, x, z, yaw, p.cabin);
    fleet.bodies.setColorAt(i, tmpColor.setHex(isEgo ? COLORS.ego : e.selected ? COLORS.selected : (COLORS[e.vtype] ?? COLORS.other)));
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
    if (e.predicted === "left" || e.predicted === "right") {
      const sx = e.predicted === "left" ? -1 : 1;
      v.arrow = { p: [sx * (e.width_m / 2 + 0.25), Math.max(1.0, p.h * 0.6), 0], s: [sx, 1, 1] };
      setPart(fleet.arrows, na++, x, z, yaw, v.arrow);
    }
    drawnVehicles.set(e.id, v);
    if (!isEgo) {
      knownTypes.set(e.id, e.vtype);
      state.vehicles[e.id] = { vtype: e.vtype, selected: e.selected, predicted: e.predicted, p_change_left: e.p_change_left, p_change_right: e.p_change_right };
    }
  }
  fleet.bodies.count = fleet.cabins.count = list.length + 1;
  fleet.lamps.count = nl;
  fleet.arrows.count = na;
  for (const m of Object.values(fleet)) {
    m.instanceMatrix.needsUpdate = true;
    if (m.instanceColor) m.instanceColor.needsUpdate = true;
  }
}

// The ego's state, its indicator phase (blinking on simulation time) and the camera behind it.
function drawEgo(msg) {
  const e = msg.ego;
  const lit = Math.floor(msg.t_s / BLINK_PERIOD_S + 1e-6) % 2 === 0;
  state.indicatorLit = { left: e.indicator_left && lit, right: e.indicator_right && lit };
  $("ind-left").classList.toggle("lit", state.indicatorLit.left);
  $("ind-right").classList.toggle("lit", state.indicatorLit.right);
  state.ego = { s_m: e.s_m, d_m: e.d_m, lane: e.lane, speed_mps: e.speed_mps, indicator_left: e.indicator_left, indicator_right: e.indicator_right, brake_light: e.brake_light, behaviour: e.behaviour };
  // third-person camera behind the ego, following its lateral position
  camera.position.set(-e.d_m, CAMERA.height_m, CAMERA.behind_m);
  camera.lookAt(-e.d_m, 0, -CAMERA.look_ahead_m);
}

// ---------------------------------------------------------------- layer 3: the planned trajectory
const PLAN_SAMPLES = 40;
const planGeometry = new THREE.BufferGeometry();
planGeometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array((PLAN_SAMPLES * 6 + 3) * 3), 3));
const planMesh = new THREE.Mesh(planGeometry, basic(COLORS.plan, { transparent: true, opacity: 0.75, side: THREE.DoubleSide, depthWrite: false }));
planMesh.renderOrder = 1;
scene3.add(planMesh);

function drawPlan(msg) {
  const p = msg.plan;
  state.plan = p;
  if (!p || p.sd_m.length < 2) { planMesh.visible = false; return; }
  const egoS = msg.ego.s_m;
  const start = [p.sd_m[0][0] + msg.ego.length_m / 2 + 0.5, p.sd_m[0][1]];
  const pts = [start, ...p.sd_m.slice(1)].map(([s, d]) => new THREE.Vector3(-d, 0.04, -(s - egoS)));
  if (pts[pts.length - 1].distanceTo(pts[0]) < 3) { planMesh.visible = false; return; }
  const curve = new THREE.CatmullRomCurve3(pts);
  const arr = planGeometry.attributes.position.array;
  const half = 0.45, headHalf = 1.2, headLen = 3.0;
  const total = curve.getLength();
  const bodyEnd = Math.max(0, 1 - headLen / total);
  let k = 0;
  const put = (v) => { arr[k++] = v.x; arr[k++] = v.y; arr[k++] = v.z; };
  const side = (t, h) => {
    const pt = curve.getPointAt(t), tan = curve.getTangentAt(t);
    return [new THREE.Vector3(pt.x - tan.z * h, pt.y, pt.z + tan.x * h), new THREE.Vector3(pt.x + tan.z * h, pt.y, pt.z - tan.x * h)];
  };
  for (let i = 0; i < PLAN_SAMPLES; i++) {
    const [a0, b0] = side((i / PLAN_SAMPLES) * bodyEnd, half), [a1, b1] = side(((i + 1) / PLAN_SAMPLES) * bodyEnd, half);
    put(a0); put(b0); put(b1); put(a0); put(b1); put(a1);
  }
  const [ha, hb] = side(bodyEnd, headHalf);
  put(ha); put(hb); put(curve.getPointAt(1));
  planGeometry.attributes.position.needsUpdate = true;
  planGeometry.computeBoundingSphere();
  planMesh.visible = true;
}

// ---------------------------------------------------------------- status, feedback, sound
let audio = null;
try { audio = new AudioContext(); } catch { audio = null; }
function audioStateNow() { return audio ? audio.state : "unavailable"; }
state.audioState = audioStateNow();
if (audio && audio.state !== "running") {
  $("sound-gate").hidden = false;
  $("sound-gate").addEventListener("click", () => audio.resume().then(() => { $("sound-gate").hidden = true; state.audioState = audioStateNow(); }));
}

function chime(accepted) {
  state.audioState = audioStateNow();
  if (!audio || audio.state !== "running") { state.soundsBlocked += 1; return false; }
  const t0 = audio.currentTime;
  const notes = accepted ? [[880, 0], [1320, 0.12]] : [[330, 0], [262, 0.15]];
  for (const [f, dt] of notes) {
    const osc = audio.createOscillator(), gain = audio.createGain();
    osc.type = accepted ? "sine" : "square";
    osc.frequency.value = f;
    gain.gain.setValueAtTime(0.0001, t0 + dt);
    gain.gain.exponentialRampToValueAtTime(0.25, t0 + dt + 0.02);
    gain.gain.exponentialRampToValueAtTime(0.0001, t0 + dt + 0.22);
    osc.connect(gain).connect(audio.destination);
    osc.start(t0 + dt);
    osc.stop(t0 + dt + 0.25);
  }
  if (accepted) state.soundsPlayed += 1;
  return true;
}

const knownTypes = new Map(); // vehicle id -> vtype, of every vehicle seen (names in feedback messages)
function vehicleName(id) {
  const vtype = knownTypes.get(id);
  if (!vtype) return id;
  const kind = vtype.replace("_", " ");
  return id === vtype ? `the ${kind}` : `${kind} ${id}`;
}

function feedbackText(fb) {
  if (fb.reason === "selected") return { kind: "accepted", text: `Selected ${vehicleName(fb.selected)}: lane change ${fb.direction} predicted` };
  if (fb.reason === "cancelled") return { kind: "cancelled", text: `Selection of ${vehicleName(fb.selected)} cancelled (pressed again)` };
  if (fb.reason === "rejected") return { kind: "rejected", text: `${vehicleName(fb.selected)} not taken: ${fb.detail || "rejected"}` };
  const why = REASONS[fb.reason] || fb.reason;
  return { kind: "rejected", text: fb.selected ? `Press on ${vehicleName(fb.selected)} ignored: ${why}` : `Press selected nothing: ${why}` };
}

// A feedback message: shown for BANNER_S of simulation time; sound when `audible`.
function onFeedback(fb, audible) {
  const shown = { ...feedbackText(fb), t_s: fb.t_s, reason: fb.reason, selected: fb.selected ?? null };
  state.lastFeedback = shown;
  state.feedback.push(shown);
  if (audible) chime(shown.kind === "accepted");
  showBanner(shown);
}

function showBanner(fb) {
  const b = $("banner");
  if (!fb) { b.hidden = true; state.banner = null; return; }
  b.className = fb.kind;
  b.textContent = fb.text;
  b.hidden = false;
  state.banner = { kind: fb.kind, text: fb.text, t_s: fb.t_s };
}

function updateBannerExpiry() {
  if (state.banner && state.t_s !== null && (state.t_s - state.banner.t_s > BANNER_S || state.t_s < state.banner.t_s - 0.05)) showBanner(null);
}

function badge(id, label, online) {
  const el = $(id);
  el.textContent = `${label}: ${online === null || online === undefined ? "n/a" : online ? "online" : "offline"}`;
  el.classList.toggle("online", online === true);
  el.classList.toggle("offline", online === false);
}

function drawStatus(msg) {
  $("mode").textContent = `${state.mode === "replay" ? "Replay" : "Live"}: ${msg.scenario} [${msg.mode}]`;
  $("clock").textContent = `t = ${msg.t_s.toFixed(1)} s`;
  $("speed").textContent = `${(msg.ego.speed_mps * 3.6).toFixed(0)} km/h`;
  if (state.mode === "live") {
    state.bridgeOnline = msg.bridge_online;
    badge("bridge", "eye tracker", msg.bridge_online);
  }
}

function fail(text) {
  state.error = text;
  const m = $("message");
  m.textContent = text;
  m.hidden = false;
}

function note(text) {
  const m = $("message");
  m.textContent = text || "";
  m.hidden = !text;
}

// ---------------------------------------------------------------- drawing loop
let pending = null; // the newest scene not drawn yet (latest wins)
let lastDrawnAt = 0;
let fpsCount = 0, fpsSince = performance.now();

function drawScene(msg) {
  state.t_s = msg.t_s;
  state.seq = msg.seq;
  state.scenario = msg.scenario;
  state.drivingMode = msg.mode;
  drawRoad(msg);
  drawEgo(msg);
  drawVehicles(msg);
  drawPlan(msg);
  drawStatus(msg);
  updateBannerExpiry();
}

function frame(now) {
  requestAnimationFrame(frame);
  if (state.mode === "replay") replayTick(now);
  const msg = pending;
  const t0 = performance.now();
  if (msg) {
    pending = null;
    drawScene(msg);
  }
  const t1 = performance.now();
  drawBackdrop();
  renderer.render(scene3, camera);
  const t2 = performance.now();
  // where a frame's time goes (moving averages, ms): building a new scene, and issuing the draw
  if (msg) state.timing.scene_ms = 0.9 * state.timing.scene_ms + 0.1 * (t1 - t0);
  state.timing.render_ms = 0.9 * state.timing.render_ms + 0.1 * (t2 - t1);
  state.framesRendered += 1;
  if (msg) {
    state.scenesDrawn += 1;
    lastDrawnAt = now;
    if (msg.published_unix_ms > 0) {
      // publish (co-simulation) -> drawn here; and the part of it until the HMI service had it
      state.latencies_ms.push(performance.timeOrigin + performance.now() - msg.published_unix_ms);
      if (msg.received_unix_ms) state.serviceLatencies_ms.push(msg.received_unix_ms - msg.published_unix_ms);
      if (state.latencies_ms.length > 2000) state.latencies_ms.splice(0, 1000);
      if (state.serviceLatencies_ms.length > 2000) state.serviceLatencies_ms.splice(0, 1000);
    }
  }
  fpsCount += 1;
  if (now - fpsSince >= 1000) {
    state.fps = (fpsCount * 1000) / (now - fpsSince);
    fpsCount = 0;
    fpsSince = now;
    adaptResolution();
  }
  if (state.mode === "live" && state.wsConnected && state.scenesDrawn > 0 && now - lastDrawnAt > 2000) badge("cosim", "co-simulation", false);
}

function adaptResolution() {
  if (RESOLUTION.fixed !== null || performance.now() < 2500) return; // not while shaders compile
  const r = renderer.getPixelRatio();
  let next = r;
  if (state.fps < MIN_FPS + 2) next = Math.max(RESOLUTION.min, r * Math.max(0.8, Math.sqrt(state.fps / (MIN_FPS + 6))));
  else if (state.fps > 1.5 * MIN_FPS) next = Math.min(RESOLUTION.max, r * 1.08);
  if (Math.abs(next - r) > 0.01) {
    renderer.setPixelRatio(next);
    resize();
  }
  state.renderScale = renderer.getPixelRatio() / (window.devicePixelRatio || 1);
}

// ---------------------------------------------------------------- live
function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  ws.onopen = () => { state.wsConnected = true; note(state.scenesDrawn ? "" : "waiting for the co-simulation service..."); };
  ws.onclose = () => {
    state.wsConnected = false;
    badge("cosim", "HMI service", false);
    note("connection to the HMI service lost; reconnecting...");
    setTimeout(connect, 1000);
  };
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    if (msg.schema === "coop.scene/1") {
      state.scenesReceived += 1;
      pending = msg;
      if (state.scenesReceived === 1) note("");
      badge("cosim", "co-simulation", true);
    } else if (msg.schema === "coop.feedback/1") {
      onFeedback(msg, true);
    } else if (msg.schema === "coop.hmi-status/1") {
      state.service = msg;
      state.cosimOnline = msg.cosim_online;
      badge("cosim", "co-simulation", msg.cosim_online);
      if (!msg.cosim_online && !state.scenesDrawn) note("waiting for the co-simulation service (coop-sim serve)...");
      if (state.scenesDrawn === 0) badge("bridge", "eye tracker", msg.bridge_online);
    }
  };
}

// ---------------------------------------------------------------- replay
const replay = { frames: [], times: [], feedback: [], t: 0, lastWall: null, rate: 1, index: -1 };

function frameIndexAt(t) {
  const ts = replay.times;
  let lo = 0, hi = ts.length - 1;
  if (hi < 0) return -1;
  if (t <= ts[0]) return 0;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (ts[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
  return lo;
}

function seek(t, audible = false) {
  const prevT = replay.t;
  replay.t = Math.max(0, Math.min(t, replay.times[replay.times.length - 1] ?? 0));
  const i = frameIndexAt(replay.t);
  if (i !== replay.index && i >= 0) { replay.index = i; pending = replay.frames[i]; }
  const frameT = replay.times[i] ?? replay.t;
  if (audible) {
    for (const fb of replay.feedback) if (fb.t_s > prevT + 1e-9 && fb.t_s <= replay.t + 1e-9) onFeedback(fb, true);
  } else {
    // scrubbing: show the feedback the driver was seeing at this time, silently
    const recent = replay.feedback.filter((fb) => fb.t_s <= frameT + 1e-9 && frameT - fb.t_s <= BANNER_S);
    showBanner(null);
    if (recent.length) { const shown = { ...feedbackText(recent[recent.length - 1]), t_s: recent[recent.length - 1].t_s }; state.lastFeedback = shown; showBanner(shown); }
  }
  $("scrub").value = String(replay.t);
  $("ttime").textContent = `${replay.t.toFixed(1)} / ${(replay.times[replay.times.length - 1] ?? 0).toFixed(1)} s`;
  state.replay.t_s = replay.t;
  return i >= 0 ? replay.times[i] : null;
}

function play() { if (replay.t >= replay.times[replay.times.length - 1]) seek(0); state.playing = true; replay.lastWall = null; $("play").textContent = "Pause"; }
function pause() { state.playing = false; $("play").textContent = "Play"; }

function replayTick(now) {
  if (!state.playing) return;
  if (replay.lastWall !== null) {
    seek(replay.t + ((now - replay.lastWall) / 1000) * replay.rate, true);
    if (replay.t >= replay.times[replay.times.length - 1]) pause();
  }
  replay.lastWall = now;
}

async function startReplay() {
  const res = await fetch("/api/replay");
  const data = await res.json();
  if (!res.ok) { fail(data.error || `replay not available (${res.status})`); return; }
  replay.frames = data.frames;
  replay.times = data.frames.map((f) => f.t_s);
  replay.feedback = data.feedback;
  for (const f of data.frames) for (const v of f.vehicles) knownTypes.set(v.id, v.vtype);
  state.replay = { run_dir: data.run_dir, duration_s: data.duration_s, frames: data.frames.length, feedback: data.feedback, marks: data.marks, t_s: 0 };
  badge("bridge", "eye tracker", null);
  $("bridge").textContent = `recorded run: ${data.feedback.length} press(es)`;
  badge("cosim", "co-simulation", null);
  $("cosim").textContent = `seed ${data.seed}`;
  const scrub = $("scrub");
  scrub.max = String(data.duration_s);
  scrub.addEventListener("input", () => { pause(); seek(Number(scrub.value)); });
  $("play").addEventListener("click", () => (state.playing ? pause() : play()));
  $("rate").addEventListener("change", () => { replay.rate = Number($("rate").value); });
  const marks = $("marks");
  for (const m of data.marks) {
    const el = document.createElement("span");
    el.className = m.kind;
    el.title = `${m.t_s.toFixed(1)} s: ${m.kind} ${m.vehicle_id}`;
    el.style.left = `${(100 * m.t_s) / Math.max(data.duration_s, 1e-6)}%`;
    marks.appendChild(el);
  }
  $("timeline").hidden = false;
  seek(0);
  const params = new URLSearchParams(location.search);
  if (params.has("t")) seek(Number(params.get("t")));
  if (params.get("play") === "1") play();
}

// Screen-space box (CSS pixels) of a part of a vehicle ("body", its "rear" face, "arrow", "brake";
// the ego also "indicator_left", "indicator_right"), or null if it is not drawn: for tests and tools.
function project(id, part = "body") {
  const v = drawnVehicles.get(id);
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
  const rect = renderer.domElement.getBoundingClientRect();
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const c of corners) {
    const p = c.project(camera);
    const sx = rect.left + ((p.x + 1) / 2) * rect.width, sy = rect.top + ((1 - p.y) / 2) * rect.height;
    x0 = Math.min(x0, sx); x1 = Math.max(x1, sx); y0 = Math.min(y0, sy); y1 = Math.max(y1, sy);
  }
  return { x: x0, y: y0, width: x1 - x0, height: y1 - y0 };
}

window.hmi = { state, seek, play, pause, project, three: { scene: scene3, renderer, camera } };

async function main() {
  try {
    const cfg = await (await fetch("/api/config")).json();
    state.mode = cfg.mode;
    requestAnimationFrame(frame);
    if (cfg.mode === "replay") await startReplay();
    else { note("connecting to the HMI service..."); connect(); }
    state.ready = true;
  } catch (err) {
    fail(`the HMI could not start: ${err.message}`);
  }
}
main();
