// Layer 3: the planned trajectory as an arrow on the road (a ribbon with a head at its end).
import * as THREE from "three";
import { COLORS } from "./state.js";
import { basic } from "./three_setup.js";

const PLAN_SAMPLES = 40;

export function createPlan(scene3) {
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(new Float32Array((PLAN_SAMPLES * 6 + 3) * 3), 3));
  const mesh = new THREE.Mesh(geometry, basic(COLORS.plan, { transparent: true, opacity: 0.75, side: THREE.DoubleSide, depthWrite: false }));
  mesh.renderOrder = 1;
  scene3.add(mesh);

  function draw(msg, state) {
    const p = state.layers === "off" ? null : msg.plan; // off: a study's drive without the layers
    state.plan = p;
    if (!p || p.sd_m.length < 2) { mesh.visible = false; return; }
    const egoS = msg.ego.s_m;
    const start = [p.sd_m[0][0] + msg.ego.length_m / 2 + 0.5, p.sd_m[0][1]];
    const pts = [start, ...p.sd_m.slice(1)].map(([s, d]) => new THREE.Vector3(-d, 0.04, -(s - egoS)));
    if (pts[pts.length - 1].distanceTo(pts[0]) < 3) { mesh.visible = false; return; }
    const curve = new THREE.CatmullRomCurve3(pts);
    const arr = geometry.attributes.position.array;
    const half = 0.45, headHalf = 1.2, headLen = 3.0;
    const total = curve.getLength();
    const bodyEnd = Math.max(0, 1 - headLen / total);
    let k = 0;
    const put = (v) => { arr[k++] = v.x; arr[k++] = v.y; arr[k++] = v.z; };
    const side = (t, h) => {
      const pt = curve.getPointAt(t), tan = curve.getTangentAt(t);
      return [new THREE.Vector3(pt.x - tan.z * h, pt.y, pt.z + tan.x * h), new THREE.Vector3(pt.x + tan.z * h, pt.y, pt.z - tan.x * h)];
    };
    for (let i = 0; i < PLAN_SAMPLES; i++) {
      const [a0, b0] = side((i / PLAN_SAMPLES) * bodyEnd, half), [a1, b1] = side(((i + 1) / PLAN_SAMPLES) * bodyEnd, half);
      put(a0); put(b0); put(b1); put(a0); put(b1); put(a1);
    }
    const [ha, hb] = side(bodyEnd, headHalf);
    put(ha); put(hb); put(curve.getPointAt(1));
    geometry.attributes.position.needsUpdate = true;
    geometry.computeBoundingSphere();
    mesh.visible = true;
  }

  return { mesh, draw };
}
