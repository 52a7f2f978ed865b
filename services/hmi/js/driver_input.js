// The driver view as an input device: the button (space, a mouse button, a gamepad or wheel
// button through the Gamepad API) and the pointer as gaze, sent up the HMI service's WebSocket,
// which publishes them on Zenoh as a bridge would. Times are the page's clock
// (performance.timeOrigin + the event's timeStamp, microseconds); the service measures the page's
// clock against its own with the ping/pong exchange answered here.

export const POINTER_HZ = 60;

// The page's clock now (us since the epoch); `t_ms` an event's timeStamp.
export function pageTimeUs(t_ms = performance.now()) {
  return Math.round((performance.timeOrigin + t_ms) * 1000);
}

export function createDriverInput(state, view, send) {
  const pointer = { x: null, y: null };
  const padsDown = new Map(); // gamepad index -> the buttons held at the last poll
  let gazeOn = false, lastGazeUs = -Infinity; // pointer gaze sent; the device time of its last sample

  // the pointer's sample at `t_us` (invalid while it is off the panels)
  function sendPointer(t_us) {
    const hit = pointer.x === null ? null : view.panelPixel(pointer.x, pointer.y);
    state.pointerSamples += 1;
    state.lastPointer = hit;
    lastGazeUs = t_us;
    send(hit ? { type: "gaze", ...hit, valid: true, device_time_us: t_us }
      : { type: "gaze", panel: state.display.panels[0].name, x_px: 0, y_px: 0, valid: false, device_time_us: t_us });
  }

  function press(input, t_ms) {
    const t_us = pageTimeUs(t_ms);
    // A tracker has a sample at every moment; the interval below has not while the page renders
    // a slow frame (software WebGL on a loaded machine: samples 0.3 s apart, and a press with
    // none in its last 0.2 s finds "no valid gaze"). So the pointer's sample of the press's own
    // moment goes first, unless a later one has gone already (the stream stays in order).
    if (gazeOn && lastGazeUs < t_us) sendPointer(t_us);
    state.presses.push({ input, device_time_us: t_us });
    send({ type: "button", input, device_time_us: t_us });
  }

  window.addEventListener("keydown", (ev) => {
    if (ev.code !== "Space" || ev.repeat) return;
    ev.preventDefault();
    press("key Space", ev.timeStamp);
  });
  window.addEventListener("mousedown", (ev) => press(`mouse ${ev.button}`, ev.timeStamp));
  window.addEventListener("contextmenu", (ev) => ev.preventDefault());
  window.addEventListener("mousemove", (ev) => { pointer.x = ev.clientX; pointer.y = ev.clientY; });
  document.addEventListener("mouseleave", () => { pointer.x = pointer.y = null; });

  // once per frame: a gamepad or wheel button that went down since the last poll is a press
  function pollGamepads() {
    for (const pad of navigator.getGamepads ? navigator.getGamepads() : []) {
      if (!pad) continue;
      const before = padsDown.get(pad.index) || [];
      const now = pad.buttons.map((b) => b.pressed);
      now.forEach((down, i) => { if (down && !before[i]) press(`gamepad ${pad.index} button ${i}`, performance.now()); });
      padsDown.set(pad.index, now);
    }
  }

  // the pointer as gaze, POINTER_HZ samples a second, and one at each press
  function startPointerGaze() {
    gazeOn = true;
    setInterval(() => sendPointer(pageTimeUs()), 1000 / POINTER_HZ);
  }

  return { pollGamepads, startPointerGaze, pointer };
}
