// The driver's world view: one off-axis camera per panel of the display set-up (/api/display,
// coop.display/1), at the eye point, its frustum the panel's rectangle as seen from the eye. A
// canvas pixel (u, v) of a panel's viewport is that panel's pixel (u / w * width_px, v / h *
// height_px): the gaze ray the co-simulation's selection casts through a panel pixel
// (coop_sim/human/display.py) is the line of sight this view renders through it.
//
// Frames: the display set-up is in the ego frame (x forward, y left, z up, metres, origin at the
// ego's centre on the ground); the scene is in the HMI's road frame (three.js x = -d, y up,
// z = -(s - s_ego), see three_setup.js). egoToScene() turns one into the other with the ego's pose.
import * as THREE from "three";
import { COLORS, SKY_COLOR } from "./state.js";

const NEAR_M = 0.3, FAR_M = 900;

// An ego-frame vector (a forward, b left, c up) in the scene frame, the ego at d_m with yaw_rad
// relative to the road (point: add the ego's lateral position).
export function egoToScene([a, b, c], ego, point) {
  const cy = Math.cos(ego.yaw_rad), sy = Math.sin(ego.yaw_rad);
  const ds = a * cy - b * sy, dd = a * sy + b * cy;
  return new THREE.Vector3(-(dd + (point ? ego.d_m : 0)), c, -ds);
}

// The viewports (CSS px) of the panels shown: `only` (one panel per window) fills the window;
// otherwise all panels side by side, each keeping its aspect, centred vertically.
export function layoutPanels(display, width, height, only) {
  const shown = only === null ? display.panels : [display.panels[only]];
  const w = width / shown.length;
  return shown.map((p) => {
    const h = only === null ? Math.min(height, (w * p.height_px) / p.width_px) : height;
    return { panel: p, x: shown.indexOf(p) * w, y: (height - h) / 2, width: w, height: h };
  });
}

export function createDriverView(renderer, container, display, only) {
  container.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(SKY_COLOR);
  scene.fog = new THREE.Fog(COLORS.grass, 250, 500);
  scene.add(new THREE.HemisphereLight(0xdfefff, 0x445533, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(-30, 60, 20);
  scene.add(sun);
  const ground = new THREE.Mesh(new THREE.PlaneGeometry(4000, 4000).rotateX(-Math.PI / 2), new THREE.MeshBasicMaterial({ color: COLORS.grass }));
  ground.position.y = -0.15; // well below the road: the depth buffer may be 16 bits (software WebGL), and 2 cm fought with it
  scene.add(ground);
  const cameras = display.panels.map(() => new THREE.PerspectiveCamera());
  let viewports = [];

  function resize() {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h, false);
    renderer.domElement.style.width = `${w}px`;
    renderer.domElement.style.height = `${h}px`;
    viewports = layoutPanels(display, w, h, only);
  }
  window.addEventListener("resize", resize);
  resize();

  // Each panel's camera for the ego's pose: at the eye, axes the panel's (x right, y up, z
  // towards the viewer), the frustum through the panel's edges.
  function place(ego) {
    const eye = egoToScene(display.eye_m, ego, true);
    display.panels.forEach((p, i) => {
      const cam = cameras[i];
      const right = egoToScene(p.right, ego, false), up = egoToScene(p.down, ego, false).negate();
      const towards = new THREE.Vector3().crossVectors(right, up); // = the panel's normal, towards the eye
      cam.position.copy(eye);
      cam.quaternion.setFromRotationMatrix(new THREE.Matrix4().makeBasis(right, up, towards));
      cam.updateMatrixWorld(true);
      const rel = egoToScene(p.centre_m.map((c, k) => c - display.eye_m[k]), ego, false);
      const dist = -rel.dot(towards), cx = rel.dot(right), cy = rel.dot(up);
      const k = NEAR_M / dist;
      cam.projectionMatrix.makePerspective((cx - p.width_m / 2) * k, (cx + p.width_m / 2) * k, (cy + p.height_m / 2) * k, (cy - p.height_m / 2) * k, NEAR_M, FAR_M);
      cam.projectionMatrixInverse.copy(cam.projectionMatrix).invert();
    });
  }

  const work = { calls: 0, triangles: 0 };
  // panels.cull(camera) before each panel, panels.restore() after the last (driver_cull.js), if set
  const hooks = { panels: null };
  function render() {
    const H = window.innerHeight;
    work.calls = work.triangles = 0;
    renderer.setScissorTest(false);
    renderer.setViewport(0, 0, window.innerWidth, H);
    renderer.setClearColor(0x000000);
    renderer.clear();
    renderer.setScissorTest(true);
    for (const v of viewports) {
      const i = display.panels.indexOf(v.panel);
      renderer.setViewport(v.x, H - v.y - v.height, v.width, v.height);
      renderer.setScissor(v.x, H - v.y - v.height, v.width, v.height);
      hooks.panels?.cull(cameras[i]);
      renderer.render(scene, cameras[i]);
      work.calls += renderer.info.render.calls;
      work.triangles += renderer.info.render.triangles;
    }
    hooks.panels?.restore();
    renderer.setScissorTest(false);
  }

  // Fragments that pass the depth test in one frame of every panel shown: the frame drawn once with
  // each fragment adding 1/255 to the red channel (additive, linear output), the canvas read back
  // and summed (a pixel counts at most 255); `covered`: the pixels with one or more. The pixel work
  // of a frame, whatever the machine's load (the benchmark's figure beside its frame rates); every
  // material is the counter's here, so transparency and depth settings of the real ones are not kept.
  function fragments() {
    const counter = new THREE.MeshBasicMaterial({ blending: THREE.AdditiveBlending, fog: false, toneMapped: false });
    counter.color.setRGB(1 / 255, 1 / 255, 1 / 255, THREE.LinearSRGBColorSpace);
    const kept = { background: scene.background, space: renderer.outputColorSpace };
    scene.background = new THREE.Color(0x000000);
    scene.overrideMaterial = counter;
    renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
    try {
      render();
      const gl = renderer.getContext(), w = gl.drawingBufferWidth, h = gl.drawingBufferHeight, px = new Uint8Array(w * h * 4);
      gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
      let sum = 0, covered = 0;
      for (let i = 0; i < px.length; i += 4) { sum += px[i]; covered += px[i] > 0 ? 1 : 0; }
      return { fragments: sum, covered, pixels: w * h };
    } finally {
      scene.overrideMaterial = null;
      scene.background = kept.background;
      renderer.outputColorSpace = kept.space;
      counter.dispose();
    }
  }

  // The panel and panel pixel under a CSS pixel of the page, or null (between or beside the panels).
  function panelPixel(x, y) {
    for (const v of viewports) {
      if (x >= v.x && x < v.x + v.width && y >= v.y && y < v.y + v.height) {
        return { panel: v.panel.name, x_px: ((x - v.x) / v.width) * v.panel.width_px, y_px: ((y - v.y) / v.height) * v.panel.height_px };
      }
    }
    return null;
  }

  // The CSS pixel of a panel pixel (where the page shows it), or null if that panel is not shown.
  function pagePixel(panel, xPx, yPx) {
    const v = viewports.find((vp) => vp.panel.name === panel);
    return v ? { x: v.x + (xPx / v.panel.width_px) * v.width, y: v.y + (yPx / v.panel.height_px) * v.height } : null;
  }

  // The CSS pixel where a scene point is drawn (the first panel shown that has it in view), or null.
  function pointPixel(world) {
    for (const v of viewports) {
      const q = world.clone().project(cameras[display.panels.indexOf(v.panel)]);
      if (Math.abs(q.x) <= 1 && Math.abs(q.y) <= 1 && q.z < 1) return { x: v.x + ((q.x + 1) / 2) * v.width, y: v.y + ((1 - q.y) / 2) * v.height, panel: v.panel.name };
    }
    return null;
  }

  return { scene, cameras, ground, hooks, place, render, resize, panelPixel, pagePixel, pointPixel, work, fragments, viewports: () => viewports };
}
