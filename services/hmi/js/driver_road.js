// The road of the driver's world view: a German motorway's carriageway from the scene's lanes,
// marked to the RMS (Richtlinien fuer die Markierung von Strassen): lane lines 0.15 m wide in 6 m
// dashes and 12 m gaps, solid 0.30 m edge lines, the entrance lane's 0.30 m block marking of 6 m
// dashes and 6 m gaps, and its end narrowing over the last TAPER_M; hard shoulder and median strip,
// guard rails (posts every 4 m), delineator posts every 50 m, kilometre signs every 500 m, and
// trees and noise barriers from a seeded draw along the road: what gives speed and distance.
//
// Objects sit at fixed road positions s and are placed relative to the ego each scene (x = -d,
// z = -(s - s_ego)); all are instanced, one draw call per kind. The GUI's tint of the ego's lane
// only when the driver view shows the GUI's layers (driver_layers.js).
import * as THREE from "three";
import { boundarySegments } from "./road.js";
import { box, finish, hash, parts, shadedBox, treeGeometry } from "./driver_models.js";
import { DRAW_ORDER } from "./driver_order.js";
import { instanced } from "./three_setup.js";
import { COLORS as GUI_COLORS } from "./state.js";

export const MARKS = Object.freeze({
  dash_m: 6, gap_m: 12, lane_w_m: 0.15, edge_w_m: 0.3, block_dash_m: 6, block_gap_m: 6, block_w_m: 0.3,
});
const TAPER_M = 60; // the entrance lane narrows to nothing over its last 60 m
const SHOULDER_M = 2.5, MEDIAN_STRIP_M = 0.75; // hard shoulder right, paved strip left (RAA 2008, EKA 1)
const DELINEATOR_EVERY_M = 50, SIGN_EVERY_M = 500, POST_EVERY_M = 4, BUCKET_M = 20;
const BEHIND_M = 80, AHEAD_M = 650, PIECE_M = 20;
const COLORS = Object.freeze({
  asphalt: 0x45484c, shoulder: 0x4d5054, mark: 0xf4f4f4, rail: 0xb8bec4, post: 0x7d8287, delineator: 0xf2f2f2, band: 0x151515,
  reflectorRight: 0xff9d1e, reflectorLeft: 0xf0f0f0, barrier: 0x7f8c84,
});

const linear = (hex) => new THREE.Color(hex).toArray();

// 50 m of guard rail with its posts and the delineator at its start (s = 50 k), centred on the
// rail; `out` is the roadside's direction in three.js x (-1 left of the road, +1 right). One
// instance per 50 m and side: software WebGL pays per instance, not per triangle.
function railTile(out, reflector) {
  const t = parts(), half = DELINEATOR_EVERY_M / 2;
  // the rail in 5 m lengths: software WebGL's depth across one triangle tens of metres long was
  // off by metres (a rail behind a car drawn over it)
  for (let z = -half; z < half; z += 5) box(t, [-0.06, 0.06], [0.55, 0.85], [z, z + 5], linear(COLORS.rail));
  for (let z = -half + 2; z < half; z += POST_EVERY_M) box(t, out > 0 ? [0.06, 0.16] : [-0.16, -0.06], [0, 0.76], [z - 0.05, z + 0.05], linear(COLORS.post));
  const x = out * 0.5, z = half; // the delineator, 0.5 m beyond the rail
  box(t, [x - 0.06, x + 0.06], [0, 1.0], [z - 0.06, z + 0.06], linear(COLORS.delineator));
  box(t, [x - 0.063, x + 0.063], [0.7, 0.95], [z - 0.063, z + 0.063], linear(COLORS.band));
  box(t, [x - 0.025, x + 0.025], [0.76, 0.9], [z + 0.063, z + 0.07], linear(reflector).map((c) => c * 1.6));
  return finish(t);
}

// A mesh of flat quads on the road, rewritten every scene: quad(a, b, c, d, hex) with corners
// [x, z] counter-clockwise seen from above; done() when all are written.
function quads(parent, material, max) {
  const pos = new Float32Array(max * 18), col = new Float32Array(max * 18), c = new THREE.Color();
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.BufferAttribute(pos, 3).setUsage(THREE.DynamicDrawUsage));
  g.setAttribute("color", new THREE.BufferAttribute(col, 3).setUsage(THREE.DynamicDrawUsage));
  const mesh = new THREE.Mesh(g, material);
  mesh.frustumCulled = false;
  parent.add(mesh);
  let n = 0;
  return {
    mesh,
    quad(a, b, cc, d, hex) {
      if (n >= max) return;
      c.setHex(hex);
      let k = n * 18;
      for (const [x, z] of [a, b, cc, a, cc, d]) { pos[k] = x; pos[k + 1] = 0; pos[k + 2] = z; col[k] = c.r; col[k + 1] = c.g; col[k + 2] = c.b; k += 3; }
      n += 1;
    },
    done() {
      g.setDrawRange(0, n * 6);
      for (const a of [g.attributes.position, g.attributes.color]) { // only what was written crosses to the GPU
        a.clearUpdateRanges();
        a.addUpdateRange(0, n * 18);
        a.needsUpdate = true;
      }
      mesh.visible = n > 0;
      n = 0;
    },
  };
}

const frac = (k, salt) => (hash(`${salt}:${k}`) % 10007) / 10007;

function signTexture(text) {
  const c = document.createElement("canvas");
  c.width = 128; c.height = 96;
  const g = c.getContext("2d");
  g.fillStyle = "#1d4f9c"; g.fillRect(0, 0, 128, 96);
  g.strokeStyle = "#ffffff"; g.lineWidth = 6; g.strokeRect(5, 5, 118, 86);
  g.fillStyle = "#ffffff"; g.font = "bold 44px sans-serif"; g.textAlign = "center"; g.textBaseline = "middle";
  g.fillText(text, 64, 50);
  return new THREE.CanvasTexture(c);
}

export function createDriverRoad(scene3) {
  const group = new THREE.Group();
  scene3.add(group);
  const basic = (color, extra = {}) => new THREE.MeshBasicMaterial({ color, ...extra });
  // the carriageway and its marks: quads written each scene into two meshes (one draw call each),
  // the marks in front of the asphalt by a depth offset (the depth buffer may have 16 bits)
  const patches = quads(group, basic(0xffffff, { vertexColors: true, side: THREE.DoubleSide }), 2048);
  const marks = quads(group, basic(0xffffff, { vertexColors: true, side: THREE.DoubleSide, polygonOffset: true, polygonOffsetFactor: -1, polygonOffsetUnits: -4 }), 2048);
  marks.mesh.position.y = 0.02;
  // after what stands on the road, the marks before the asphalt (driver_order.js)
  marks.mesh.renderOrder = DRAW_ORDER.marks;
  patches.mesh.renderOrder = DRAW_ORDER.asphalt;
  // every roadside box (rails, posts, delineators and their bands and reflectors, barriers, sign
  // posts) one instance of a shaded unit box, in its own colour; every tree one of a tree: two draw calls
  const furniture = instanced(shadedBox(), new THREE.MeshBasicMaterial({ vertexColors: true }), 1024, group);
  const trees = instanced(treeGeometry(), new THREE.MeshBasicMaterial({ vertexColors: true }), 200, group);
  furniture.name = "furniture"; trees.name = "trees"; patches.mesh.name = "patches"; marks.mesh.name = "marks";
  const [barriers, signPosts] = [COLORS.barrier, COLORS.post].map((hex) => ({ furniture: true, hex }));
  const tiles = { left: instanced(railTile(-1, COLORS.reflectorLeft), new THREE.MeshBasicMaterial({ vertexColors: true }), 32, group),
    right: instanced(railTile(1, COLORS.reflectorRight), new THREE.MeshBasicMaterial({ vertexColors: true }), 32, group) };
  const signs = new Map(); // km text -> its mesh (a few in view)
  const ramp = { mesh: null, key: "" };
  const m4 = new THREE.Matrix4(), v3 = new THREE.Vector3(), s3 = new THREE.Vector3(), q = new THREE.Quaternion(), col = new THREE.Color();
  const up = new THREE.Vector3(0, 1, 0);
  const counters = new Map();

  function put(target, [x, y, z], [sx, sy, sz], yaw = 0, colour = null) {
    const mesh = target.furniture ? furniture : target, hex = colour ?? (target.furniture ? target.hex : null);
    const i = counters.get(mesh) ?? 0;
    if (i >= mesh.instanceMatrix.count) return;
    m4.compose(v3.set(x, y, z), q.setFromAxisAngle(up, yaw), s3.set(sx, sy, sz));
    mesh.setMatrixAt(i, m4);
    if (hex !== null) mesh.setColorAt(i, col.setHex(hex));
    counters.set(mesh, i + 1);
  }
  // a flat patch of the road from s0 to s1 at d (centre), `width` wide, in pieces of at most
  // PIECE_M, shorter near the eye (a quarter of their distance, at least 2 m): software WebGL's
  // depth across a long triangle, or one the near plane clips, is off by up to metres (the road
  // was drawn over the lower half of a car 12 m ahead)
  const patch = (q, s0, s1, d, width, egoS, hex = COLORS.mark) => {
    for (let a = s0, b; a < s1; a = b) {
      b = Math.min(s1, a + Math.min(PIECE_M, Math.max(2, 0.25 * Math.abs(a - egoS))));
      const za = -(a - egoS), zb = -(b - egoS), x0 = -d - width / 2, x1 = -d + width / 2;
      q.quad([x0, za], [x1, za], [x1, zb], [x0, zb], hex);
    }
  };
  const dashes = (from, to, d, dash, gap, width, egoS) => {
    const lo = Math.max(from, egoS - BEHIND_M), hi = Math.min(to, egoS + AHEAD_M);
    for (let s0 = Math.ceil(lo / (dash + gap)) * (dash + gap); s0 + dash <= hi; s0 += dash + gap) patch(marks, s0, s0 + dash, d, width, egoS);
  };
  const solid = (from, to, d, width, egoS) => {
    const lo = Math.max(from, egoS - BEHIND_M), hi = Math.min(to, egoS + AHEAD_M);
    if (hi > lo) patch(marks, lo, hi, d, width, egoS);
  };

  function drawRamp(r, egoS) {
    const pts = r.ramp_sd_m || [];
    const key = JSON.stringify(pts);
    if (key !== ramp.key) {
      if (ramp.mesh) { group.remove(ramp.mesh); ramp.mesh.geometry.dispose(); ramp.mesh = null; }
      ramp.key = key;
      if (pts.length > 1) {
        const half = r.lane_width_m / 2 + 0.8;
        const edge = pts.map(([s, d], i) => {
          const [s0, d0] = pts[Math.max(0, i - 1)], [s1, d1] = pts[Math.min(pts.length - 1, i + 1)];
          const l = Math.hypot(s1 - s0, d1 - d0);
          const ns = (-(d1 - d0) / l) * half, nd = ((s1 - s0) / l) * half;
          return [[-(d - nd), -0.005, -(s - ns)], [-(d + nd), -0.005, -(s + ns)]];
        });
        const pos = [];
        for (let i = 0; i < edge.length - 1; i++) {
          const [r0, l0] = edge[i], [r1, l1] = edge[i + 1];
          pos.push(...r0, ...l1, ...l0, ...r0, ...r1, ...l1);
        }
        const g = new THREE.BufferGeometry();
        g.setAttribute("position", new THREE.Float32BufferAttribute(pos, 3));
        ramp.mesh = new THREE.Mesh(g, basic(COLORS.asphalt, { side: THREE.DoubleSide }));
        ramp.mesh.renderOrder = DRAW_ORDER.asphalt;
        group.add(ramp.mesh);
      }
    }
    if (ramp.mesh) ramp.mesh.position.z = egoS;
  }

  function signFor(km, egoS, d) {
    const text = km.toFixed(1).replace(".", ",");
    let sign = signs.get(text);
    if (!sign) {
      sign = new THREE.Mesh(new THREE.PlaneGeometry(0.9, 0.68), new THREE.MeshBasicMaterial({ map: signTexture(text) }));
      signs.set(text, sign);
      group.add(sign);
    }
    sign.visible = true;
    sign.position.set(-d, 2.0, -(km * 1000 - egoS));
    put(signPosts, [-d, 0.85, -(km * 1000 - egoS) + 0.03], [0.08, 1.7, 0.08]);
  }

  // tint: the ego's lane in the GUI's tint (the driver view showing the GUI's layers)
  function draw(msg, tint = false) {
    const r = msg.road, egoS = msg.ego.s_m, w = r.lane_width_m;
    counters.clear();
    for (const s of signs.values()) s.visible = false;
    // main lanes that reach the scene's view ahead (coop_sim/hmi/scene.py: 300 m) drawn on to the
    // haze, as the road goes on (one that ends in between is drawn longer until it is in view)
    const main = r.lanes.filter((l) => l.lane >= 0).map((l) => (l.end_s_m >= egoS + 299 ? { ...l, end_s_m: egoS + AHEAD_M } : l));
    if (!main.length) return;
    const byLane = new Map([...r.lanes.filter((l) => l.lane < 0), ...main].map((l) => [l.lane, l]));
    const top = Math.max(...main.map((l) => l.lane));
    const from = Math.min(...main.map((l) => l.start_s_m)), to = Math.max(...main.map((l) => l.end_s_m));
    const acc = byLane.get(-1);
    const rightEdge = -w / 2, leftEdge = (top + 0.5) * w;
    // asphalt: the lanes, the shoulder, the median strip; the entrance lane up to its taper
    for (const l of main) patch(patches, l.start_s_m, l.end_s_m, l.centre_d_m, w, egoS, tint && l.lane === r.ego_lane ? GUI_COLORS.egoLane : COLORS.asphalt);
    patch(patches, from, to, leftEdge + MEDIAN_STRIP_M / 2, MEDIAN_STRIP_M, egoS, COLORS.shoulder);
    const accEnd = acc ? acc.end_s_m - TAPER_M : null;
    if (acc) {
      patch(patches, acc.start_s_m, accEnd, acc.centre_d_m, w, egoS, COLORS.asphalt);
      patch(patches, from, acc.start_s_m, rightEdge - SHOULDER_M / 2, SHOULDER_M, egoS, COLORS.shoulder);
      patch(patches, acc.start_s_m, acc.end_s_m, rightEdge - w - SHOULDER_M / 2, SHOULDER_M, egoS, COLORS.shoulder);
      patch(patches, acc.end_s_m, to, rightEdge - SHOULDER_M / 2, SHOULDER_M, egoS, COLORS.shoulder);
      // the taper: from the entrance lane's full width to nothing at the lane line, and its edge line
      const za = -(accEnd - egoS), zb = -(acc.end_s_m - egoS), xr = -(rightEdge - w), xl = -rightEdge, e = MARKS.edge_w_m;
      patches.quad([xr, za], [xl, za], [xl, zb], [xl, zb], COLORS.asphalt);
      marks.quad([xr - e / 2, za], [xr + e / 2, za], [xl + e / 2, zb], [xl - e / 2, zb], COLORS.mark);
      solid(acc.start_s_m, accEnd, rightEdge - w + MARKS.edge_w_m / 2, MARKS.edge_w_m, egoS);
      dashes(acc.start_s_m, accEnd, rightEdge, MARKS.block_dash_m, MARKS.block_gap_m, MARKS.block_w_m, egoS);
      solid(from, acc.start_s_m, rightEdge + MARKS.edge_w_m / 2, MARKS.edge_w_m, egoS);
      solid(acc.end_s_m, to, rightEdge + MARKS.edge_w_m / 2, MARKS.edge_w_m, egoS);
    } else {
      patch(patches, from, to, rightEdge - SHOULDER_M / 2, SHOULDER_M, egoS, COLORS.shoulder);
      solid(from, to, rightEdge + MARKS.edge_w_m / 2, MARKS.edge_w_m, egoS);
    }
    solid(from, to, leftEdge - MARKS.edge_w_m / 2, MARKS.edge_w_m, egoS);
    for (let k = 0; k < top; k++) {
      for (const seg of boundarySegments(byLane.get(k), byLane.get(k + 1))) {
        if (seg.dashed) dashes(seg.from, seg.to, (k + 0.5) * w, MARKS.dash_m, MARKS.gap_m, MARKS.lane_w_m, egoS);
        else solid(seg.from, seg.to, (k + 0.5) * w, MARKS.lane_w_m, egoS);
      }
    }
    patches.done();
    marks.done();
    drawRamp(r, egoS);

    // the roadside, both sides: d of the guard rail and the delineators, left (median) and right
    const lo = Math.max(from, egoS - BEHIND_M), hi = Math.min(to, egoS + AHEAD_M);
    const outerRight = (s) => (acc && s >= acc.start_s_m - 150 && s <= acc.end_s_m ? rightEdge - w : rightEdge) - SHOULDER_M;
    const sides = [{ d: () => leftEdge + MEDIAN_STRIP_M + 0.6, out: 1, tiles: tiles.left }, { d: (s) => outerRight(s) - 0.6, out: -1, tiles: tiles.right }];
    const rampLo = (r.ramp_sd_m || []).length ? r.ramp_sd_m[0][0] : Infinity;
    const opening = (s) => acc && s >= Math.min(rampLo, acc.start_s_m) && s <= acc.start_s_m; // where the ramp joins: no rail between
    for (const side of sides) {
      for (let s0 = Math.floor(lo / DELINEATOR_EVERY_M) * DELINEATOR_EVERY_M; s0 < hi; s0 += DELINEATOR_EVERY_M) {
        const c = s0 + DELINEATOR_EVERY_M / 2;
        if (side.out < 0 && opening(c)) continue;
        put(side.tiles, [-side.d(c), 0, -(c - egoS)], [1, 1, 1]);
      }
    }
    for (let s = Math.ceil(lo / SIGN_EVERY_M) * SIGN_EVERY_M; s < hi; s += SIGN_EVERY_M) signFor(s / 1000, egoS, outerRight(s) - 1.4);
    // trees and noise barriers beyond the guard rails: a seeded draw per 20 m of road and side
    for (const side of sides) {
      for (let k = Math.floor(lo / BUCKET_M); k * BUCKET_M < hi; k++) {
        const s = k * BUCKET_M, tag = side.out > 0 ? "L" : "R";
        const block = Math.floor(s / 300);
        if (side.out < 0 && frac(block, "barrier") < 0.3 && !opening(s)) {
          put(barriers, [-(side.d(s) - 3.5), 2.0, -(s + BUCKET_M / 2 - egoS)], [0.25, 4.0, BUCKET_M]);
          continue;
        }
        for (let j = 0; j < 2; j++) {
          if (frac(k * 2 + j, `tree${tag}`) > 0.55) continue;
          const off = 9 + 22 * frac(k * 2 + j, `off${tag}`), ds = BUCKET_M * frac(k * 2 + j, `s${tag}`), h = 5 + 7 * frac(k * 2 + j, `h${tag}`);
          const x = -(side.d(s) + side.out * off), z = -(s + ds - egoS);
          put(trees, [x, 0, z], [h, h, h], k, frac(k, "shade") < 0.5 ? 0xffffff : 0xd8e8c8);
        }
      }
    }
    for (const mesh of [furniture, trees, tiles.left, tiles.right]) {
      mesh.count = counters.get(mesh) ?? 0;
      mesh.visible = mesh.count > 0;
      mesh.instanceMatrix.clearUpdateRanges();
      mesh.instanceMatrix.addUpdateRange(0, mesh.count * 16);
      mesh.instanceMatrix.needsUpdate = true;
      if (mesh.instanceColor) mesh.instanceColor.needsUpdate = true;
    }
  }

  return { group, draw };
}
