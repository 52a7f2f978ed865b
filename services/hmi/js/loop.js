// The frame loop: once per animation frame, the newest scene not drawn yet (latest wins) is drawn,
// then the frame rendered; frame rate, latencies and where a frame's time goes into the state.
export function createFrameLoop({ state, view, drawScene, beforeFrame, status }) {
  const loop = { pending: null, lastDrawnAt: 0, fpsCount: 0, fpsSince: performance.now() };

  function frame(now) {
    requestAnimationFrame(frame);
    beforeFrame(now);
    const msg = loop.pending;
    const t0 = performance.now();
    if (msg) {
      loop.pending = null;
      drawScene(msg);
    }
    const t1 = performance.now();
    view.render();
    const t2 = performance.now();
    // where a frame's time goes (moving averages, ms): building a new scene, and issuing the draw
    if (msg) state.timing.scene_ms = 0.9 * state.timing.scene_ms + 0.1 * (t1 - t0);
    state.timing.render_ms = 0.9 * state.timing.render_ms + 0.1 * (t2 - t1);
    state.framesRendered += 1;
    if (msg) {
      state.scenesDrawn += 1;
      loop.lastDrawnAt = now;
      if (msg.published_unix_ms > 0) {
        // publish (co-simulation) -> drawn here; and the part of it until the HMI service had it
        state.latencies_ms.push(performance.timeOrigin + performance.now() - msg.published_unix_ms);
        if (msg.received_unix_ms) state.serviceLatencies_ms.push(msg.received_unix_ms - msg.published_unix_ms);
        if (state.latencies_ms.length > 2000) state.latencies_ms.splice(0, 1000);
        if (state.serviceLatencies_ms.length > 2000) state.serviceLatencies_ms.splice(0, 1000);
      }
    }
    loop.fpsCount += 1;
    if (now - loop.fpsSince >= 1000) {
      state.fps = (loop.fpsCount * 1000) / (now - loop.fpsSince);
      loop.fpsCount = 0;
      loop.fpsSince = now;
      view.adaptResolution(state);
    }
    if (state.mode === "live" && state.wsConnected && state.scenesDrawn > 0 && now - loop.lastDrawnAt > 2000) status.badge("cosim", "co-simulation", false);
  }

  return {
    submit(msg) { loop.pending = msg; }, // the scene to draw next (replaces one not drawn yet)
    start() { requestAnimationFrame(frame); },
  };
}
