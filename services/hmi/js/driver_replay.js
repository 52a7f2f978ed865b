// The driver view replaying a recorded run (the HMI started with --replay): what the participant
// saw from the driver's seat at a time of the run, with the gaze point the run took in (a ring at
// that panel pixel), the presses (the ring flashes, the timeline marks them) and what each press
// selected (the vehicle drawn selected by the scene, the feedback as the live note said it).
//
// The time comes from the GUI's timeline (timeline.js posts it on the REPLAY_CHANNEL broadcast
// channel: a GUI window beside the driver's drives both), from ?t=T, or from seek(t), which
// resolves once the frame is on screen (the capture command steps it frame by frame).
import { FEEDBACK_REASONS } from "./contracts.js";
import { BANNER_S } from "./state.js";

export const REPLAY_CHANNEL = "coop-sim-replay";
const PRESS_FLASH_S = 0.3; // the gaze ring shows a press this long
const NO_GAZE = "this run kept no gaze session: the view is shown without the gaze point";

// The index of the last of the sorted `times` at or before t (0 before the first; -1 if empty).
export function lastAt(times, t) {
  let lo = 0, hi = times.length - 1;
  if (hi < 0) return -1;
  if (t <= times[0]) return 0;
  while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (times[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
  return lo;
}

export function createDriverReplay(state, { draw, view, say, refresh = () => {} }) {
  const marker = document.getElementById("gaze"), clock = document.getElementById("rtime");
  const run = { frames: [], times: [], gaze: [], gazeTimes: [], feedback: [], presses: [], index: -1 };
  let playing = false, lastWall = null;

  // the gaze sample the run had taken in by time t, on the page (null: none, invalid or on a panel not shown)
  function gazeAt(t) {
    const j = lastAt(run.gazeTimes, t);
    const g = j >= 0 && run.gazeTimes[j] <= t + 1e-9 ? run.gaze[j] : null;
    if (!g || !g.valid) return { sample: g, page: null };
    return { sample: g, page: view.pagePixel(g.panel, g.x_px, g.y_px) };
  }

  function overlay(t) {
    const { sample, page } = gazeAt(t);
    state.gaze = sample ? { ...sample, page } : null;
    marker.hidden = page === null;
    if (page) marker.style.transform = `translate(${page.x}px, ${page.y}px)`;
    const pressed = run.presses.some((p) => p.t_s <= t + 1e-9 && t - p.t_s < PRESS_FLASH_S);
    marker.classList.toggle("pressed", pressed);
    state.pressShown = pressed;
    const recent = run.feedback.filter((fb) => fb.t_s <= t + 1e-9 && t - fb.t_s <= BANNER_S);
    const fb = recent.length ? recent[recent.length - 1] : null;
    state.lastFeedback = fb;
    say(fb ? `${FEEDBACK_REASONS[fb.reason] || fb.reason}${fb.selected ? `: ${fb.selected}` : ""}` : run.gaze.length ? "" : NO_GAZE);
  }

  // Show the run at time t (clamped to it): its frame drawn, the overlay placed. Returns the
  // frame's time (the time of the step shown).
  function show(t) {
    const end = run.times[run.times.length - 1] ?? 0;
    state.replay.t_s = Math.max(0, Math.min(t, end));
    const i = lastAt(run.times, state.replay.t_s);
    if (i < 0) return null;
    if (i !== run.index) { run.index = i; draw(run.frames[i]); }
    overlay(run.times[i]);
    refresh(); // the cockpit: the feedback the overlay found, the indicators at this time
    clock.textContent = `${state.replay.t_s.toFixed(2)} / ${end.toFixed(1)} s`;
    return run.times[i];
  }

  // show(t), rendered, and resolved once the browser has put that frame on screen (two frames on)
  function seek(t) {
    const frameT = show(t);
    view.render();
    state.framesRendered += 1;
    return new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => resolve(frameT))));
  }

  // once a frame while playing on its own (?play=1, play()): advance with the wall clock
  function tick(now) {
    if (!playing) return;
    if (lastWall !== null) show(state.replay.t_s + (now - lastWall) / 1000);
    lastWall = now;
    if (state.replay.t_s >= state.replay.duration_s) playing = false;
  }

  // Take a run (/api/replay's answer); follow the GUI's timeline of the same run.
  function start(data, params) {
    run.frames = data.frames;
    run.times = data.frames.map((f) => f.t_s);
    run.gaze = data.gaze;
    run.gazeTimes = data.gaze.map((g) => g.t_s);
    run.feedback = data.feedback;
    run.presses = data.presses;
    state.replay = { run_dir: data.run_dir, duration_s: data.duration_s, frames: data.frames.length, gaze: data.gaze.length, presses: data.presses, t_s: 0 };
    const channel = typeof BroadcastChannel === "function" ? new BroadcastChannel(REPLAY_CHANNEL) : null;
    if (channel) channel.onmessage = (ev) => { if (ev.data && ev.data.run_dir === data.run_dir) { playing = false; show(ev.data.t_s); } };
    show(params.has("t") ? Number(params.get("t")) : 0);
    if (params.get("play") === "1") { playing = true; lastWall = null; }
  }

  return { start, seek, show, tick, play: () => { playing = true; lastWall = null; }, pause: () => { playing = false; } };
}
