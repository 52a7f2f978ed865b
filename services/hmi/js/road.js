// Layer 1: the road and its lane marks, the ego's lane tinted, and an on-ramp where there is one.
// Lanes and marks are instanced (one draw call each): with software WebGL every draw call counts.
import * as THREE from "three";
import { COLORS } from "./state.js";
import { basic, instanced } from "./three_setup.js";

const MAX_LANES = 16, MAX_MARKS = 800;
const DASH_M = 6, GAP_M = 12, MARK_W_M = 0.15;

// Where the boundary between lane k (right) and lane k+1 (left) is dashed (both exist) or solid.
export function boundarySegments(a, b) {
  if (!a && !b) return [];
  if (!a || !b) { const l = a || b; return [{ from: l.start_s_m, to: l.end_s_m, dashed: false }]; }
  const lo = Math.max(a.start_s_m, b.start_s_m), hi = Math.min(a.end_s_m, b.end_s_m);
  if (lo >= hi) return [{ from: a.start_s_m, to: a.end_s_m, dashed: false }, { from: b.start_s_m, to: b.end_s_m, dashed: false }];
  const out = [{ from: lo, to: hi, dashed: true }];
  const from = Math.min(a.start_s_m, b.start_s_m), to = Math.max(a.end_s_m, b.end_s_m);
  if (from < lo) out.push({ from, to: lo, dashed: false });
  if (to > hi) out.push({ from: hi, to, dashed: false });
  return out;
}

// The road in `scene3`; draw(msg) redraws it from a scene message.
export function createRoad(scene3, shared) {
  const road = new THREE.Group();
  scene3.add(road);
  const lanePatches = instanced(shared.unitPlane, basic(0xffffff), MAX_LANES, road);
  const marks = instanced(shared.unitPlane, basic(COLORS.mark), MAX_MARKS, road);
  marks.position.y = 0.02;
  const ramp = { mesh: null, key: "" }; // the ramp's mesh, rebuilt only when its points change
  const patchMatrix = new THREE.Matrix4(), patchColor = new THREE.Color();

  // a patch of the road from sFrom to sTo, centred at dCentre, `width` wide (ego at the origin)
  function patchAt(mesh, i, sFrom, sTo, dCentre, width, egoS) {
    patchMatrix.makeScale(width, 1, Math.max(sTo - sFrom, 0.01)).setPosition(-dCentre, 0, -((sFrom + sTo) / 2 - egoS));
    mesh.setMatrixAt(i, patchMatrix);
  }

  function drawRamp(r, egoS) {
    const key = JSON.stringify(r.ramp_sd_m || []);
    if (key !== ramp.key) {
      if (ramp.mesh) { road.remove(ramp.mesh); ramp.mesh.geometry.dispose(); ramp.mesh = null; }
      ramp.key = key;
      const pts = r.ramp_sd_m || [];
      if (pts.length > 1) {
        // a ribbon along the centre line, offset at each point along the mean of its segments' normals
        const half = r.lane_width_m / 2;
        const edge = pts.map(([s, d], i) => {
          const [s0, d0] = pts[Math.max(0, i - 1)], [s1, d1] = pts[Math.min(pts.length - 1, i + 1)];
          const l = Math.hypot(s1 - s0, d1 - d0);
          const ns = (-(d1 - d0) / l) * half, nd = ((s1 - s0) / l) * half; // left normal (s, d)
          return [[-(d - nd), -0.01, -(s - ns)], [-(d + nd), -0.01, -(s + ns)]]; // right, left edge in three.js
        });
        const pos = [];
        for (let i = 0; i < edge.length - 1; i++) {
          const [r0, l0] = edge[i], [r1, l1] = edge[i + 1];
          pos.push(...r0, ...l1, ...l0, ...r0, ...r1, ...l1);
        }
        const g = new THREE.BufferGeometry();
        g.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
        g.computeVertexNormals();
        ramp.mesh = new THREE.Mesh(g, basic(COLORS.asphalt, { side: THREE.DoubleSide }));
        road.add(ramp.mesh);
      }
    }
    if (ramp.mesh) ramp.mesh.position.z = egoS;
  }

  // tint = false: the ego's lane not tinted (the driver view without the GUI's layers)
  function draw(msg, tint = true) {
    const r = msg.road, egoS = msg.ego.s_m, w = r.lane_width_m;
    const byLane = new Map(r.lanes.map((l) => [l.lane, l]));
    const lanes = r.lanes.slice(0, MAX_LANES);
    lanes.forEach((l, i) => {
      patchAt(lanePatches, i, l.start_s_m, l.end_s_m, l.centre_d_m, w, egoS);
      lanePatches.setColorAt(i, patchColor.setHex(tint && l.lane === r.ego_lane ? COLORS.egoLane : COLORS.asphalt));
    });
    lanePatches.count = lanes.length;
    let n = 0;
    const ids = lanes.map((l) => l.lane);
    for (let k = Math.min(...ids) - 1; k <= Math.max(...ids); k++) {
      const d = (k + 0.5) * w;
      for (const seg of boundarySegments(byLane.get(k), byLane.get(k + 1))) {
        if (!seg.dashed) {
          if (n < MAX_MARKS) patchAt(marks, n++, seg.from, seg.to, d, MARK_W_M * 1.4, egoS);
          continue;
        }
        for (let s0 = Math.ceil(seg.from / (DASH_M + GAP_M)) * (DASH_M + GAP_M); s0 + DASH_M <= seg.to && n < MAX_MARKS; s0 += DASH_M + GAP_M) {
          patchAt(marks, n++, s0, s0 + DASH_M, d, MARK_W_M, egoS);
        }
      }
    }
    marks.count = n;
    for (const m of [lanePatches, marks]) m.instanceMatrix.needsUpdate = true;
    if (lanePatches.instanceColor) lanePatches.instanceColor.needsUpdate = true;
    drawRamp(r, egoS);
  }

  return { group: road, draw };
}
