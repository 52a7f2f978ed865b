// The page's one state object and the constants its modules share.
//
// createState() makes the state object: main.js creates it once, passes it to the modules that
// read or write it, and exposes it as window.hmi.state (what the page drew, for tests and tools).
// Everything else a module keeps (meshes, caches, the replay's frames) belongs to the object its
// factory returned.

export const COLORS = Object.freeze({
  car: 0xc8c8c8, sports_car: 0xffc800, truck: 0x7c7c7c, van: 0xf4f4f4, other: 0xb0b0b0,
  ego: 0x1e90ff, selected: 0xe01010, arrow: 0xff1010, plan: 0x00e0a0,
  asphalt: 0x3b3d40, egoLane: 0x5b6675, mark: 0xf2f2f2, grass: 0x56734a,
  brakeOn: 0xff1a1a, brakeOff: 0x4a1010, indOn: 0xffa000, indOff: 0x3a2a10,
});
export const SKY_COLOR = 0x8fb0cf;
export const HEIGHT_M = Object.freeze({ car: 1.45, sports_car: 1.25, truck: 3.8, van: 2.4, ego: 1.45, other: 1.5 });
export const BLINK_PERIOD_S = 0.6; // indicator lamp: lit for the first half of each period of simulation time
export const BANNER_S = 2.5; // a press's feedback stays on screen this long (simulation time)
export const CAMERA = Object.freeze({ height_m: 5.5, behind_m: 20.0, look_ahead_m: 45.0, fov_deg: 30 });
export const MIN_FPS = 30; // the adaptive render resolution holds at least this frame rate

export function createState() {
  return {
    mode: null, scenario: null, drivingMode: null, t_s: null, seq: null,
    scenesReceived: 0, scenesDrawn: 0, framesRendered: 0, fps: 0,
    latencies_ms: [], serviceLatencies_ms: [], feedback: [], lastFeedback: null, banner: null,
    soundsPlayed: 0, soundsBlocked: 0, audioState: "none",
    bridgeOnline: null, cosimOnline: null, wsConnected: false, service: null,
    ego: null, vehicles: {}, plan: null, indicatorLit: { left: false, right: false },
    layers: "on", // "off": a study drive without the GUI's layers (no plan, prediction arrows or selection drawn)
    replay: null, playing: false, error: null, ready: false, renderScale: 1, timing: { scene_ms: 0, render_ms: 0 },
    softwareGl: null, // set when the renderer is made: whether WebGL is a software renderer
  };
}
