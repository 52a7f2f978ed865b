// three.js set-up: the renderer, the scene with its lights and camera, the backdrop, the render
// resolution, and the helpers the layers build their meshes with.
//
// Frames: scene positions are road coordinates (s along the road, d to the left). three.js here:
// x = -d (right is +x), y up, z = -(s - s_ego) (forward is -z); the ego sits at the origin.
import * as THREE from "three";
import { CAMERA, COLORS, MIN_FPS, SKY_COLOR } from "./state.js";

export const basic = (color, extra = {}) => new THREE.MeshBasicMaterial({ color, ...extra });
export const lambert = (color) => new THREE.MeshLambertMaterial({ color });

// An instanced mesh whose instances are rewritten every scene, none drawn yet, added to `parent`.
export function instanced(geometry, material, count, parent) {
  const m = new THREE.InstancedMesh(geometry, material, count);
  m.instanceMatrix.setUsage(THREE.DynamicDrawUsage);
  m.frustumCulled = false;
  m.count = 0;
  parent.add(m);
  return m;
}

function softwareRenderer() {
  const gl = document.createElement("canvas").getContext("webgl2");
  if (!gl) return false;
  const info = gl.getExtension("WEBGL_debug_renderer_info");
  const name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
  gl.getExtension("WEBGL_lose_context")?.loseContext();
  return /swiftshader|llvmpipe|software/i.test(name);
}

// The WebGL renderer (throws where WebGL is not available). Multisampling only on a GPU: a
// software renderer spends most of its time on it (?aa=1 or ?aa=0 decides).
export function createRenderer(state, params) {
  const aa = params.get("aa");
  state.softwareGl = softwareRenderer();
  return new THREE.WebGLRenderer({ antialias: aa === null ? !state.softwareGl : aa === "1", stencil: false, alpha: false });
}

// The view: the renderer's canvas in `container`, the scene, its camera and lights.
export function createView(renderer, container, params) {
  // Render resolution: adapted to hold MIN_FPS (software WebGL, e.g. headless Chromium's SwiftShader,
  // is bound by pixels shaded); ?render_scale=R fixes it to R x the device pixel ratio.
  const resolution = { max: Math.min(window.devicePixelRatio || 1, 2), min: 0.4, fixed: null };
  const fixed = Number(params.get("render_scale"));
  if (fixed > 0) resolution.fixed = fixed * (window.devicePixelRatio || 1);
  renderer.setPixelRatio(resolution.fixed ?? resolution.max);
  container.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  const sky = new THREE.Color(SKY_COLOR), grass = new THREE.Color(COLORS.grass);
  renderer.autoClear = false; // sky and grass are two scissored clears (see drawBackdrop), not shaded pixels
  scene.fog = new THREE.Fog(COLORS.grass, 200, 330); // the far road fades into the grass
  const camera = new THREE.PerspectiveCamera(CAMERA.fov_deg, 1, 0.5, 600);
  scene.add(new THREE.HemisphereLight(0xdfefff, 0x445533, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(-30, 60, 20);
  scene.add(sun);

  function resize() {
    const w = window.innerWidth, h = window.innerHeight;
    renderer.setSize(w, h, false);
    renderer.domElement.style.width = `${w}px`;
    renderer.domElement.style.height = `${h}px`;
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }
  window.addEventListener("resize", resize);
  resize();

  // The backdrop: sky above the horizon, grass below, as two clears of the frame (a clear costs far
  // less than shading a ground plane, which matters for software WebGL).
  const horizon = new THREE.Vector3();
  function drawBackdrop() {
    const size = renderer.getDrawingBufferSize(new THREE.Vector2());
    horizon.set(camera.position.x, 0, camera.position.z - camera.far).project(camera);
    const y = Math.round(Math.min(1, Math.max(0, (horizon.y + 1) / 2)) * size.y); // rows from the bottom
    renderer.setScissorTest(true);
    for (const [color, y0, h] of [[sky, y, size.y - y], [grass, 0, y]]) {
      if (h <= 0) continue;
      renderer.setScissor(0, y0 / renderer.getPixelRatio(), size.x / renderer.getPixelRatio(), h / renderer.getPixelRatio());
      renderer.setClearColor(color);
      renderer.clear(true, true, false);
    }
    renderer.setScissorTest(false);
  }

  // once a second: a lower resolution while the frame rate is short of MIN_FPS, a higher one when
  // there is room (not in the first 2.5 s, while shaders compile)
  function adaptResolution(state) {
    if (resolution.fixed !== null || performance.now() < 2500) return;
    const r = renderer.getPixelRatio();
    let next = r;
    if (state.fps < MIN_FPS + 2) next = Math.max(resolution.min, r * Math.max(0.8, Math.sqrt(state.fps / (MIN_FPS + 6))));
    else if (state.fps > 1.5 * MIN_FPS) next = Math.min(resolution.max, r * 1.08);
    if (Math.abs(next - r) > 0.01) {
      renderer.setPixelRatio(next);
      resize();
    }
    state.renderScale = renderer.getPixelRatio() / (window.devicePixelRatio || 1);
  }

  return {
    renderer, scene, camera,
    // geometries the layers share: a 1 x 1 m patch on the road (scaled per use) and a unit box
    shared: { unitPlane: new THREE.PlaneGeometry(1, 1).rotateX(-Math.PI / 2), unitBox: new THREE.BoxGeometry(1, 1, 1) },
    render() {
      drawBackdrop();
      renderer.render(scene, camera);
    },
    adaptResolution,
  };
}
