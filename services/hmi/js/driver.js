// coop-sim driver view: the world from the driver's eye through the display set-up the selection
// uses (driver_view.js): the motorway (driver_road.js), the perceived vehicles by type
// (driver_fleet.js, driver_models.js) and the ego's cockpit with its head-up instruments
// (driver_cockpit.js), from the scene messages. The GUI's layers (lane tint, plan, prediction
// arrows, the selection's red) are drawn over it only when the drive asks for them (a scene's
// driver_layers: "on", driver_layers.js); by default they are the GUI screen's, as in the paper.
// ?world=plain draws today's boxes instead (road.js, vehicles.js: the benchmark's yardstick, and a
// fallback for a slow PC; the layers as the drive asks, too); window.driver.world(name) switches. Open /driver for all panels side by side,
// /driver?panel=N for panel N alone (one browser window per physical panel, fullscreen). The GUI
// (/, main.js) stays the second screen.
//
// It is also the driver's input device (driver_input.js): space, a mouse button or a gamepad
// button presses; with the service's --pointer-gaze the pointer stands in for gaze. Its WebSocket
// (/ws/driver) needs the HMI's secret: open the address the HMI printed (/driver?token=...) once.
// Replay (the HMI started with --replay): the recorded run from the driver's seat with its gaze
// point, presses and selections, following the GUI's timeline (driver_replay.js); /driver?run=...
// names a run of a batch or study dataset as the GUI's run picker does.
// Page state for tests and tools: window.driver. Nothing is drawn or sent at import: main() does it.
import { SCHEMAS, FEEDBACK_REASONS } from "./contracts.js";
import { createCockpit } from "./driver_cockpit.js";
import { createPanelCulling } from "./driver_cull.js";
import { createFleet } from "./driver_fleet.js";
import { createDriverInput } from "./driver_input.js";
import { createDriverLayers, layersShown } from "./driver_layers.js";
import { createDriverReplay } from "./driver_replay.js";
import { DRAW_ORDER } from "./driver_order.js";
import { createDriverRoad } from "./driver_road.js";
import { createDriverView } from "./driver_view.js";
import { authorized, NO_SECRET } from "./input.js";
import { createRoad } from "./road.js";
import { COLORS, MIN_FPS, SKY_COLOR } from "./state.js";
import { createRenderer } from "./three_setup.js";
import { createVehicles } from "./vehicles.js";
import * as THREE from "three";

function createDriverState() {
  return {
    ready: false, display: null, config: null, t_s: null, scenesReceived: 0, scenesDrawn: 0, framesRendered: 0, fps: 0,
    world: null, cockpit: null, ego: null, shown: [], layers: "off", overlay: null, wsConnected: false, presses: [], pointerSamples: 0, lastPointer: null, feedback: [], vehicles: {}, error: null,
  };
}

const MIN_SCALE = 0.4; // the lowest render resolution, x the device pixel ratio
const SKY = 0x9dbad6, HAZE = 0xc4d3df, GRASS = 0x5d7a48; // the world's sky, its haze at the horizon, the grass

async function main() {
  const params = new URLSearchParams(location.search);
  const state = createDriverState();
  const note = document.getElementById("note");
  const say = (text) => { note.textContent = text; note.hidden = !text; };
  try {
    state.config = await (await fetch("/api/config")).json();
    state.display = await (await fetch("/api/display")).json();
  } catch (err) {
    say(`the driver view could not start: ${err.message}`);
    return;
  }
  const only = params.has("panel") ? Number(params.get("panel")) : null;
  if (only !== null && !(Number.isInteger(only) && only >= 0 && only < state.display.panels.length)) {
    say(`?panel=${params.get("panel")}: the set-up ${state.display.name} has panels 0-${state.display.panels.length - 1}`);
    return;
  }
  const renderer = createRenderer(state, params);
  // Render resolution: lowered while the frame rate is short of MIN_FPS and raised again when
  // there is room (a stalled page also starves the pointer's gaze samples and the button's
  // timing); ?render_scale=R fixes it at R x the device pixel ratio (tests, benchmark, capture).
  // Page and panel pixels are CSS pixels either way: the projection does not change.
  // A software renderer starts at half resolution (a GPU at full), so the first seconds are not lost.
  const dpr = window.devicePixelRatio || 1, fixedScale = Number(params.get("render_scale")) || null;
  state.renderScale = fixedScale ?? (state.softwareGl ? 0.5 : 1);
  renderer.setPixelRatio(state.renderScale * dpr);
  const view = createDriverView(renderer, document.getElementById("view"), state.display, only);
  const shared = { unitPlane: new THREE.PlaneGeometry(1, 1).rotateX(-Math.PI / 2), unitBox: new THREE.BoxGeometry(1, 1, 1) };
  const knownTypes = new Map(); // vehicle id -> vtype, of every vehicle seen (the cockpit names the selected one)
  const worlds = {}; // built when first shown
  const build = {
    // the driver's world: motorway, vehicles by type, cockpit; distance haze towards the horizon
    world() {
      const group = new THREE.Group();
      const road = createDriverRoad(group), fleet = createFleet(group, shared);
      const cockpit = createCockpit(group, state.display), layers = createDriverLayers(group, fleet.heightOf);
      return {
        group, fog: new THREE.Fog(HAZE, 90, 850), sky: SKY, ground: GRASS, groundLast: true, panels: createPanelCulling(group),
        draw(msg, on) {
          road.draw(msg, on);
          fleet.draw(msg, state, on);
          layers.draw(msg, on);
          state.overlay = { ...layers.shown };
        },
        tick(t) {
          fleet.tick(t);
          const feedback = state.config.mode === "replay" ? state.lastFeedback : state.feedback.at(-1);
          cockpit.update({ ego: state.ego, mode: state.mode, t_s: t, feedback, vtypeOf: (id) => knownTypes.get(id) });
          state.cockpit = cockpit.shown;
        },
        spot: (name) => view.pointPixel(cockpit.spotWorld(name)),
        info: fleet.info,
      };
    },
    // today's view: the GUI's boxes (and its lane tint, prediction arrows and selection, when shown)
    plain() {
      const group = new THREE.Group();
      const road = createRoad(group, shared), vehicles = createVehicles(group, shared, { ego: false });
      const gui = { indicatorLit: { left: false, right: false }, vehicles: {}, layers: "off" };
      return {
        group, fog: new THREE.Fog(COLORS.grass, 250, 500), sky: SKY_COLOR, ground: COLORS.grass,
        draw(msg, on) {
          gui.layers = on ? "on" : "off";
          road.draw(msg, on);
          vehicles.draw(msg, gui);
          state.vehicles = gui.vehicles;
          state.overlay = null;
        },
        tick() { state.cockpit = null; }, spot: () => null, info: () => null,
      };
    },
  };
  let world = null, lastMsg = null, pending = null, ws = null;
  function useWorld(name) {
    if (!build[name]) throw new Error(`no world ${name}: ${Object.keys(build).join(", ")}`);
    if (!worlds[name]) { worlds[name] = build[name](); view.scene.add(worlds[name].group); }
    for (const [k, w] of Object.entries(worlds)) w.group.visible = k === name;
    world = worlds[name];
    view.scene.fog = world.fog;
    view.hooks.panels = params.get("cull") === "0" ? null : world.panels ?? null; // ?cull=0: every instance in every panel (the tests' reference)
    view.scene.background.setHex(world.sky);
    view.ground.material.color.setHex(world.ground);
    // the grass drawn after everything opaque: only the pixels nothing else covers are shaded
    // (software WebGL tests depth before shading)
    view.ground.renderOrder = world.groundLast ? DRAW_ORDER.grass : 0;
    state.world = name;
    if (lastMsg) draw(lastMsg);
  }
  let sceneAt = performance.now();

  function draw(msg) {
    lastMsg = msg;
    sceneAt = performance.now();
    state.t_s = msg.t_s;
    state.ego = msg.ego;
    state.mode = msg.mode;
    state.shown = msg.vehicles.map((v) => ({ id: v.id, vtype: v.vtype, s_m: v.s_m, d_m: v.d_m, length_m: v.length_m, selected: v.selected }));
    for (const v of msg.vehicles) knownTypes.set(v.id, v.vtype);
    state.layers = layersShown(msg) ? "on" : "off"; // the drive's say: the GUI's layers here too, or not (the default)
    world.draw(msg, state.layers === "on");
    view.place(msg.ego);
    refresh();
    state.scenesDrawn += 1;
  }

  // the simulation time now: the replay's; live, the last scene's and the time since it came (at most a scene period)
  const simTime = () => (state.config.mode === "replay" && state.replay ? state.replay.t_s : (state.t_s ?? 0) + Math.min((performance.now() - sceneAt) / 1000, 0.1));
  function refresh() { if (state.ego) world.tick(simTime()); }
  useWorld(params.get("world") === "plain" ? "plain" : "world");

  const send = (m) => { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(m)); };
  const input = createDriverInput(state, view, send);
  const replay = createDriverReplay(state, { draw, view, say, refresh });
  const still = params.get("capture") === "1" && state.config.mode === "replay";
  let fpsCount = 0, fpsSince = performance.now();
  function frame(now) {
    requestAnimationFrame(frame);
    input.pollGamepads();
    if (state.config.mode === "replay") replay.tick(now);
    if (pending) { draw(pending); pending = null; } else refresh();
    if (!still) view.render(); // ?capture=1: only seek() renders (the capture command steps the frames)
    state.framesRendered += 1;
    fpsCount += 1;
    if (now - fpsSince >= 1000) {
      state.fps = (fpsCount * 1000) / (now - fpsSince);
      fpsCount = 0;
      fpsSince = now;
      if (fixedScale === null && !still && now > 1500) adapt();
    }
  }

  function adapt() {
    const r = state.renderScale;
    const next = state.fps < MIN_FPS ? Math.max(MIN_SCALE, r * Math.max(0.4, Math.sqrt(state.fps / MIN_FPS)))
      : state.fps > 1.5 * MIN_FPS ? Math.min(1, r * 1.1) : r;
    if (Math.abs(next - r) > 0.01) { state.renderScale = next; renderer.setPixelRatio(next * dpr); view.resize(); }
  }

  function connect() {
    ws = new WebSocket(`ws://${location.host}/ws/driver`);
    ws.onopen = () => { state.wsConnected = true; send({ type: "hello", role: "driver", pointer: state.config.pointer_gaze }); say(""); };
    ws.onclose = async () => {
      state.wsConnected = false;
      say("connection to the HMI service lost; reconnecting...");
      const again = await authorized().catch(() => true); // the service away: try again
      if (again) setTimeout(connect, 1000);
      else say(NO_SECRET);
    };
    ws.onmessage = (ev) => {
      let msg;
      try { msg = JSON.parse(ev.data); } catch { return; }
      if (msg.schema === SCHEMAS.scene) { state.scenesReceived += 1; pending = msg; }
      else if (msg.schema === "coop.ping/1") send({ type: "pong", sent_us: msg.sent_us, page_us: Math.round((performance.timeOrigin + performance.now()) * 1000) });
      else if (msg.schema === SCHEMAS.feedback) {
        state.feedback.push(msg);
        say(FEEDBACK_REASONS[msg.reason] || msg.reason);
        setTimeout(() => say(""), 2500);
      }
    };
  }

  window.driver = {
    state,
    show: (msg) => { draw(msg); },
    pagePixel: view.pagePixel,
    panelPixel: view.panelPixel,
    viewports: () => view.viewports().map((v) => ({ panel: v.panel.name, x: v.x, y: v.y, width: v.width, height: v.height })),
    world: (name) => { useWorld(name); return state.world; },
    // where a reading of the cockpit's instruments (indicator_left, indicator_right, speed, light, outline) is on the page
    cockpitPixel: (name) => world.spot(name),
    // where the page draws a road point (s, d, height above the road; metres), or null
    scenePixel: ([s, d, h]) => (state.ego ? view.pointPixel(new THREE.Vector3(-d, h, -(s - state.ego.s_m))) : null),
    vehicleInfo: (id) => world.info(id),
    // draw calls and triangles of the last frame, all panels (the benchmark's count of the work)
    frameWork: () => ({ ...view.work }),
    // fragments that pass the depth test in a frame, all panels (driver_view.js: the pixel work, load aside)
    frameFragments: () => view.fragments(),
    seek: replay.seek,
    play: replay.play,
    pause: replay.pause,
  };
  requestAnimationFrame(frame);
  if (state.config.mode === "replay") {
    const run = params.get("run");
    const res = await fetch(run ? `/api/replay?run=${encodeURIComponent(run)}` : "/api/replay");
    const data = await res.json();
    if (!res.ok) { state.error = data.error || `replay not available (${res.status})`; say(state.error); state.ready = true; return; }
    replay.start(data, params);
  } else if (state.config.mode === "live" && !state.config.authorized) {
    say(NO_SECRET);
  } else if (state.config.mode === "live") {
    connect();
    if (state.config.pointer_gaze) input.startPointerGaze();
  }
  state.ready = true;
}

main();
