// What comes into the page: the HMI service's live stream (WebSocket /ws: scenes, press feedback,
// presence) and a recorded run (/api/replay). Each source hands what it gets to the `sink` main.js
// gives it: sink.scene(msg) (latest wins: the frame loop draws the newest) and sink.feedback(fb).
// A driver button on the page (keyboard or gamepad) would be one more source here, with the same sink.
import { SCHEMAS } from "./contracts.js";

// The HMI's WebSockets need its secret, which a page gets by being opened once with the address the
// HMI printed (/?token=..., /driver?token=...): the HMI keeps it in a cookie of the page.
export const NO_SECRET =
  "This page was opened without the HMI's token: open the address coop-sim hmi printed when it started (…?token=…).";

// Whether the HMI takes this page's WebSockets (a cookie from an HMI since restarted is not its secret).
export async function authorized() {
  return (await (await fetch("/api/config")).json()).authorized === true;
}

export function createInputs(state, status, sink) {
  // the live stream; reconnects a second after it is lost, unless the HMI no longer takes it
  function connectLive() {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    ws.onopen = () => { state.wsConnected = true; status.note(state.scenesDrawn ? "" : "waiting for the co-simulation service..."); };
    ws.onclose = async () => {
      state.wsConnected = false;
      status.badge("cosim", "HMI service", false);
      status.note("connection to the HMI service lost; reconnecting...");
      const again = await authorized().catch(() => true); // the service away: try again
      if (again) setTimeout(connectLive, 1000);
      else status.note(NO_SECRET);
    };
    ws.onmessage = (ev) => {
      let msg;
      try { msg = JSON.parse(ev.data); } catch { return; }
      if (msg.schema === SCHEMAS.scene) {
        state.scenesReceived += 1;
        sink.scene(msg);
        if (state.scenesReceived === 1) status.note("");
        status.badge("cosim", "co-simulation", true);
      } else if (msg.schema === SCHEMAS.feedback) {
        sink.feedback(msg);
      } else if (msg.schema === SCHEMAS.hmi_status) {
        state.service = msg;
        if (msg.layers === "on" || msg.layers === "off") state.layers = msg.layers; // the drive's layers, before its first scene
        state.cosimOnline = msg.cosim_online;
        status.badge("cosim", "co-simulation", msg.cosim_online);
        if (!msg.cosim_online && !state.scenesDrawn) status.note(msg.link_problem ? `Not linked to the co-simulation service: ${msg.link_problem}` : "waiting for the co-simulation service (coop-sim serve)...");
        if (state.scenesDrawn === 0) status.badge("bridge", "eye tracker", msg.bridge_online);
      }
    };
  }

  // the recorded run the service replays, or null (the page says why) when it has none
  async function loadReplay() {
    // a batch's run picker opens the page as /?run=SCENARIO/MODE/SEED: ask for that run
    const run = new URLSearchParams(window.location.search).get("run");
    const res = await fetch(run ? `/api/replay?run=${encodeURIComponent(run)}` : "/api/replay");
    const data = await res.json();
    if (!res.ok) { status.fail(data.error || `replay not available (${res.status})`); return null; }
    return data;
  }

  return { connectLive, loadReplay };
}
