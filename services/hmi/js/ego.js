// The ego (layer 2's state; its mesh is one of the fleet's, see vehicles.js): the indicator phase,
// blinking on simulation time, the status bar's indicator arrows, and the camera behind the ego.
import { BLINK_PERIOD_S, CAMERA } from "./state.js";

export function createEgo(camera) {
  const indLeft = document.getElementById("ind-left"), indRight = document.getElementById("ind-right");

  function draw(msg, state) {
    const e = msg.ego;
    const lit = Math.floor(msg.t_s / BLINK_PERIOD_S + 1e-6) % 2 === 0;
    state.indicatorLit = { left: e.indicator_left && lit, right: e.indicator_right && lit };
    indLeft.classList.toggle("lit", state.indicatorLit.left);
    indRight.classList.toggle("lit", state.indicatorLit.right);
    state.ego = { s_m: e.s_m, d_m: e.d_m, lane: e.lane, speed_mps: e.speed_mps, indicator_left: e.indicator_left, indicator_right: e.indicator_right, brake_light: e.brake_light, behaviour: e.behaviour };
    // third-person camera behind the ego, following its lateral position
    camera.position.set(-e.d_m, CAMERA.height_m, CAMERA.behind_m);
    camera.lookAt(-e.d_m, 0, -CAMERA.look_ahead_m);
  }

  return { draw };
}
