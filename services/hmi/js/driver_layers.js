// The GUI's layers over the driver's world, drawn only when the drive asks for them: a scene with
// driver_layers: "on" (coop-sim serve --driver-layers on, a study's [drives] driver_layers) and
// its layers on. Off by default, as in the paper, where the layers live on the GUI screen.
//
// This module's meshes are the plan's arrow on the road (the GUI's own, plan.js) and a red arrow
// beside each vehicle whose lane change is predicted (the GUI's shape, vehicles.js); the ego lane's
// tint and the selection's red are colours of the road and the fleet (driver_road.js,
// driver_fleet.js), which driver.js tells with the same answer. Off, nothing of it is drawn: no
// draw call, no pixel.
import * as THREE from "three";
import { createPlan } from "./plan.js";
import { COLORS } from "./state.js";
import { instanced } from "./three_setup.js";
import { arrowGeometry } from "./vehicles.js";

const MAX_ARROWS = 256;

// Whether the driver view shows the GUI's layers for scene `msg`.
export const layersShown = (msg) => msg.driver_layers === "on" && msg.layers !== "off";

// The overlay in `scene3`; heightOf(vtype, length_m) is the height of a vehicle's model (the arrow
// stands beside its body, as on the GUI).
export function createDriverLayers(scene3, heightOf) {
  const group = new THREE.Group();
  scene3.add(group);
  const plan = createPlan(group);
  plan.mesh.material.fog = false; // an overlay: as bright at 150 m as at 15 m
  const arrows = instanced(arrowGeometry(), new THREE.MeshBasicMaterial({ color: COLORS.arrow, side: THREE.DoubleSide, fog: false }), MAX_ARROWS, group);
  arrows.name = "prediction-arrows";
  const m4 = new THREE.Matrix4(), local = new THREE.Matrix4(), v3 = new THREE.Vector3(), s3 = new THREE.Vector3(), noRot = new THREE.Quaternion();
  const shown = { on: false, plan: false, arrows: 0 };

  // Redraw from a scene message; `on`: whether the layers are shown (layersShown(msg)).
  function draw(msg, on) {
    const planState = { layers: on ? "on" : "off" };
    plan.draw(msg, planState);
    let n = 0;
    for (const e of on ? msg.vehicles : []) {
      if ((e.predicted !== "left" && e.predicted !== "right") || n >= MAX_ARROWS) continue;
      const sx = e.predicted === "left" ? -1 : 1; // three.js x is to the right: left is -x
      m4.makeRotationY(e.yaw_rad).setPosition(-e.d_m, 0, -(e.s_m - msg.ego.s_m));
      local.compose(v3.set(sx * (e.width_m / 2 + 0.25), Math.max(1.0, heightOf(e.vtype, e.length_m) * 0.6), 0), noRot, s3.set(sx, 1, 1));
      arrows.setMatrixAt(n++, local.premultiply(m4));
    }
    arrows.count = n;
    arrows.visible = n > 0;
    arrows.instanceMatrix.needsUpdate = true;
    Object.assign(shown, { on, plan: plan.mesh.visible, arrows: n });
  }

  return { group, draw, shown };
}
