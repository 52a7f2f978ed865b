// coop-sim driver HMI: the paper's four layers drawn from scene messages (SCHEMAS.scene) with three.js.
//   (1) road and lane marks, the ego's lane tinted (road.js); (2) the ego from behind with brake
//   lights and indicators (ego.js, vehicles.js); (3) the planned trajectory as an arrow on the road
//   (plan.js); (4) the perceived vehicles, a red arrow on the side of each predicted lane change,
//   driver-selected vehicles red (vehicles.js). A scene with layers: "off" (a study's drive without
//   the layers) draws (1) and (2) only: no plan, no prediction arrows, no selection.
// Live: scenes, press feedback and presence over the HMI service's WebSocket (/ws). Replay: the
// run's scenes from /api/replay on a timeline (timeline.js). The page draws what the messages say;
// it computes no belief of its own. Page state for tests and tools: window.hmi.
//
// This module is the entry: main() builds the renderer and the scene, wires the modules (none of
// which does anything when imported) around the one state object, and starts the frame loop.
import { createChime } from "./audio.js";
import { createEgo } from "./ego.js";
import { createInputs, NO_SECRET } from "./input.js";
import { createFrameLoop } from "./loop.js";
import { createPlan } from "./plan.js";
import { createRoad } from "./road.js";
import { createState } from "./state.js";
import { createBanner, createStatusBar } from "./status.js";
import { createRenderer, createView } from "./three_setup.js";
import { createTimeline } from "./timeline.js";
import { createVehicles } from "./vehicles.js";

function main() {
  const params = new URLSearchParams(location.search);
  const state = createState();
  const status = createStatusBar(state);
  let renderer;
  try {
    renderer = createRenderer(state, params);
  } catch (err) {
    status.fail(`WebGL is not available in this browser (${err.message}); the HMI needs WebGL.`);
    throw err;
  }
  const view = createView(renderer, document.getElementById("view"), params);
  // the layers, in the order they are drawn (the ego's indicator phase before the fleet's lamps)
  const road = createRoad(view.scene, view.shared);
  const vehicles = createVehicles(view.scene, view.shared);
  const plan = createPlan(view.scene);
  const ego = createEgo(view.camera);
  const chime = createChime(state);
  const banner = createBanner(state, { nameOf: vehicles.nameOf, chime: chime.play });

  function drawScene(msg) {
    state.t_s = msg.t_s;
    state.seq = msg.seq;
    state.scenario = msg.scenario;
    state.drivingMode = msg.mode;
    state.layers = msg.layers === "off" ? "off" : "on"; // the scene says whether this drive shows the layers
    road.draw(msg);
    ego.draw(msg, state);
    vehicles.draw(msg, state);
    plan.draw(msg, state);
    status.draw(msg);
    banner.expire();
  }

  const loop = createFrameLoop({
    state, view, drawScene, status,
    beforeFrame: (now) => { if (state.mode === "replay") timeline.tick(now); },
  });
  const timeline = createTimeline(state, { submit: loop.submit, banner });
  // a scene teaches the vehicles' types when it arrives, not only when drawn: a press's feedback can
  // arrive before the next frame draws the vehicle it names
  const receiveScene = (msg) => { vehicles.learnTypes([msg]); loop.submit(msg); };
  const inputs = createInputs(state, status, { scene: receiveScene, feedback: (fb) => banner.feedback(fb, true) });

  window.hmi = {
    state,
    seek: timeline.seek,
    play: timeline.play,
    pause: timeline.pause,
    project: (id, part = "body") => vehicles.project(id, part, view.camera, renderer.domElement),
    three: { scene: view.scene, renderer, camera: view.camera },
  };

  // the service says live or replay; then the frame loop runs and the input starts
  (async () => {
    try {
      const cfg = await (await fetch("/api/config")).json();
      state.mode = cfg.mode;
      loop.start();
      if (cfg.mode === "replay") {
        const data = await inputs.loadReplay();
        if (data) {
          vehicles.learnTypes(data.frames);
          status.showRecording(data);
          timeline.start(data, params);
        }
      } else if (!cfg.authorized) {
        status.note(NO_SECRET);
      } else {
        status.note("connecting to the HMI service...");
        inputs.connectLive();
      }
      state.ready = true;
    } catch (err) {
      status.fail(`the HMI could not start: ${err.message}`);
    }
  })();
}

main();
