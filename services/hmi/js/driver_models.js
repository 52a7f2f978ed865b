// Procedural low-poly vehicle models for the driver's world view, one per SUMO vehicle type the
// scenarios use (car, sports car, van, truck with trailer, bus), told apart by their silhouettes:
// a car's glasshouse and boot, a sports car's low fastback and spoiler, a van's tall box behind a
// short bonnet, a truck's cab, chassis gap and trailer, a bus's window band. No third-party assets.
//
// A model is built for the type's nominal size and scaled to each vehicle's length and width (its
// height stays the type's). Frame: the vehicle's own (x right, y up, z backwards; centre of the
// footprint at the origin, on the ground), metres. Each part is a vertex colour that the instance's
// paint multiplies: white parts take the paint, glass and tyres stay dark whatever the paint.
import * as THREE from "three";

// height (m) and wheel radius (m) by type; the sizes SUMO gives are length and width only
// (sumo_nets/vtypes.add.xml), heights from typical vehicles of each class
export const TYPE_SHAPES = Object.freeze({
  car: { height_m: 1.45, wheel_m: 0.32, length_m: 4.5, width_m: 1.8 },
  sports_car: { height_m: 1.22, wheel_m: 0.33, length_m: 4.4, width_m: 1.9 },
  van: { height_m: 2.45, wheel_m: 0.35, length_m: 5.5, width_m: 2.0 },
  truck: { height_m: 3.9, wheel_m: 0.5, length_m: 16.5, width_m: 2.55 },
  bus: { height_m: 3.2, wheel_m: 0.5, length_m: 12.0, width_m: 2.55 },
});

// The model of a vehicle type SUMO names (one the scenarios do not use is drawn by its size).
export function modelOf(vtype, length_m) {
  if (TYPE_SHAPES[vtype]) return vtype;
  if (/bus|coach/.test(vtype)) return "bus";
  if (/truck|trailer|lorry/.test(vtype) || length_m > 9) return "truck";
  if (/van|delivery/.test(vtype) || length_m > 5.2) return "van";
  return "car";
}

const PAINT = [1, 1, 1], GLASS = [0.012, 0.018, 0.026], DARK = [0.025, 0.025, 0.028], TRIM = [0.1, 0.1, 0.11];

// Paints by type, drawn per vehicle by a seeded hash of its id (common German registrations'
// colours; sports cars yellow, orange or red, as the paper's and the GUI's yellow one)
export const PAINTS = Object.freeze({
  car: [0xf0f0f0, 0x1c1c1e, 0xb9bdc2, 0x6d7176, 0x1f3350, 0x2f5d8a, 0x8e1c1c, 0xc9b48a, 0x2e4a3a, 0xe6e6e6, 0x45484c],
  sports_car: [0xffc400, 0xd4141a, 0xff6a00, 0xffd21f, 0xff8c00],
  van: [0xf4f4f4, 0xf4f4f4, 0xeeeeee, 0xb9bdc2, 0xe8c200, 0x2f5d8a],
  truck: [0xf2f2f2, 0xb3231c, 0x23508f, 0x2f5a3a, 0xe3b300, 0xdddddd],
  bus: [0xf2f2f2, 0xf1c232, 0xe4e4e4, 0x2c6fb0, 0xc8102e],
  trailer: [0xf0f0f0, 0xdcdcdc, 0xd8d0b8, 0x2f5d8a, 0x9aa0a6, 0xf0f0f0],
});

// FNV-1a of a text: the seeded draw of a vehicle's paint and indicator phase (the same id, the same
// draw, in every run and on every page).
export function hash(text) {
  let h = 0x811c9dc5;
  for (let i = 0; i < text.length; i++) { h ^= text.charCodeAt(i); h = Math.imul(h, 0x01000193); }
  return h >>> 0;
}

// ----- geometry builders: every part becomes triangles with a colour, merged into one geometry

function addGeometry(out, geometry, color) {
  const g = geometry.index ? geometry.toNonIndexed() : geometry;
  g.computeVertexNormals();
  const pos = g.attributes.position.array, nor = g.attributes.normal.array;
  for (let i = 0; i < pos.length; i++) { out.pos.push(pos[i]); out.nor.push(nor[i]); }
  for (let i = 0; i < pos.length / 3; i++) out.col.push(...color);
  g.dispose();
}

// a box from (x0, y0, z0) to (x1, y1, z1)
function box(out, [x0, x1], [y0, y1], [z0, z1], color) {
  const g = new THREE.BoxGeometry(x1 - x0, y1 - y0, z1 - z0).translate((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2);
  addGeometry(out, g, color);
}

// a side profile [[z, y], ...] (counter-clockwise seen from the right) extruded `width` wide about x = 0
function prism(out, profile, width, color) {
  const shape = new THREE.Shape(profile.map(([z, y]) => new THREE.Vector2(z, y)));
  const g = new THREE.ExtrudeGeometry(shape, { depth: width, bevelEnabled: false, curveSegments: 1 });
  g.rotateY(-Math.PI / 2).translate(width / 2, 0, 0); // shape x -> z, extrusion -> x (a rotation: faces stay outwards)
  addGeometry(out, g, color);
}

// Lighting baked into the vertex colours (a fixed sun high on the left, behind; sky light from
// above): the view draws with unlit materials, whose pixels cost software WebGL a fraction of lit
// ones. Shading by face normal, in the object's frame (vehicles turn only a few degrees).
const SUN = new THREE.Vector3(-0.45, 0.85, 0.3).normalize();
export function shade(nx, ny, nz) {
  return 0.58 + 0.42 * Math.max(0, nx * SUN.x + ny * SUN.y + nz * SUN.z) + 0.08 * ny;
}

export function finish(out) {
  for (let i = 0; i < out.col.length; i += 3) {
    const k = shade(out.nor[i], out.nor[i + 1], out.nor[i + 2]);
    out.col[i] *= k; out.col[i + 1] *= k; out.col[i + 2] *= k;
  }
  return indexed(out.pos, out.col, null);
}

export const parts = () => ({ pos: [], nor: [], col: [] });
export { box, prism, addGeometry };

// The bodies: { body, trailer? } geometries, axles [[z, radius]], lamp places and the silhouette
// (the side profile the dashboard draws of a selected vehicle).
function car(L, W, H) {
  const b = parts(), f = -L / 2, r = L / 2;
  const profile = [[f, 0.28], [r, 0.28], [r, 0.86], [r - 0.25, 0.96], [f + 1.2, 0.92], [f + 0.2, 0.78], [f, 0.62]];
  prism(b, profile, W, PAINT);
  prism(b, [[f + 1.2, 0.91], [r - 0.28, 0.95], [r - 1.05, H - 0.06], [f + 1.95, H - 0.07]], W * 0.86, GLASS);
  box(b, [-W * 0.41, W * 0.41], [H - 0.08, H], [f + 1.95, r - 1.05], PAINT); // roof
  box(b, [-W / 2 + 0.05, W / 2 - 0.05], [0.14, 0.3], [f + 0.5, r - 0.5], DARK); // underbody
  box(b, [-W / 2 + 0.02, W / 2 - 0.02], [0.26, 0.46], [r - 0.06, r + 0.03], DARK); // rear bumper
  box(b, [-W / 2 + 0.02, W / 2 - 0.02], [0.26, 0.44], [f - 0.03, f + 0.06], DARK); // front bumper
  for (const s of [-1, 1]) box(b, s < 0 ? [-W / 2 - 0.16, -W / 2] : [W / 2, W / 2 + 0.16], [0.95, 1.06], [f + 1.3, f + 1.42], DARK); // mirrors
  return {
    body: finish(b), axles: [[f + 0.85, 0.32], [r - 0.8, 0.32]],
    lamps: { rearY: 0.8, rearZ: r + 0.01, frontY: 0.66, frontZ: f - 0.01, centreBrake: [0, 0.99, r - 0.27] },
    silhouette: profile.concat([[f + 1.95, H], [r - 1.05, H]]),
  };
}

function sportsCar(L, W, H) {
  const b = parts(), f = -L / 2, r = L / 2;
  const profile = [[f, 0.22], [r, 0.22], [r, 0.76], [r - 0.35, 0.82], [f + 1.6, 0.76], [f + 0.3, 0.6], [f, 0.48]];
  prism(b, profile, W, PAINT);
  prism(b, [[f + 1.6, 0.75], [r - 0.38, 0.81], [r - 1.35, H - 0.05], [f + 2.35, H - 0.06]], W * 0.8, GLASS);
  box(b, [-W * 0.37, W * 0.37], [H - 0.07, H], [f + 2.3, r - 1.45], PAINT);
  box(b, [-W / 2 + 0.04, W / 2 - 0.04], [0.09, 0.24], [f + 0.4, r - 0.4], DARK);
  box(b, [-W / 2 + 0.06, W / 2 - 0.06], [0.2, 0.36], [r - 0.04, r + 0.03], DARK); // diffuser
  box(b, [-W * 0.46, W * 0.46], [0.93, 0.98], [r - 0.32, r - 0.08], DARK); // the spoiler
  for (const s of [-0.55, 0.55]) box(b, [s - 0.04, s + 0.04], [0.8, 0.94], [r - 0.24, r - 0.16], DARK);
  for (const s of [-1, 1]) box(b, s < 0 ? [-W / 2 - 0.14, -W / 2] : [W / 2, W / 2 + 0.14], [0.8, 0.9], [f + 1.7, f + 1.82], PAINT);
  return {
    body: finish(b), axles: [[f + 0.95, 0.33], [r - 0.95, 0.34]],
    lamps: { rearY: 0.66, rearZ: r + 0.01, frontY: 0.52, frontZ: f - 0.01, centreBrake: null },
    silhouette: profile.concat([[f + 2.35, H], [r - 1.35, H]]),
  };
}

function van(L, W, H) {
  const b = parts(), f = -L / 2, r = L / 2;
  const profile = [[f, 0.32], [r, 0.32], [r, H], [f + 1.55, H], [f + 0.6, 1.12], [f, 0.98]];
  prism(b, profile, W, PAINT);
  prism(b, [[f + 0.64, 1.16], [f + 2.3, 1.16], [f + 2.3, H - 0.28], [f + 1.42, H - 0.12]], W + 0.02, GLASS); // windscreen, cab windows
  box(b, [-W / 2 + 0.15, -0.06], [1.35, H - 0.35], [r, r + 0.02], GLASS); // rear door windows
  box(b, [0.06, W / 2 - 0.15], [1.35, H - 0.35], [r, r + 0.02], GLASS);
  box(b, [-W / 2 + 0.04, W / 2 - 0.04], [0.16, 0.34], [f + 0.5, r - 0.4], DARK);
  box(b, [-W / 2, W / 2], [0.3, 0.5], [r - 0.04, r + 0.05], DARK);
  box(b, [-W / 2, W / 2], [0.3, 0.52], [f - 0.04, f + 0.06], DARK);
  for (const s of [-1, 1]) box(b, s < 0 ? [-W / 2 - 0.2, -W / 2] : [W / 2, W / 2 + 0.2], [1.15, 1.4], [f + 0.75, f + 0.85], DARK);
  return {
    body: finish(b), axles: [[f + 0.9, 0.35], [r - 1.1, 0.35]],
    lamps: { rearY: 0.95, rearZ: r + 0.02, frontY: 0.8, frontZ: f - 0.01, centreBrake: [0, H - 0.08, r + 0.02] },
    silhouette: profile,
  };
}

function truck(L, W, H) {
  const b = parts(), t = parts(), f = -L / 2, r = L / 2, cabEnd = f + 2.35, cabTop = 3.05;
  box(b, [-W / 2, W / 2], [0.55, cabTop], [f, cabEnd], PAINT); // the cab
  prism(b, [[f + 0.35, cabTop], [cabEnd, cabTop], [cabEnd, H - 0.1], [f + 0.9, H - 0.25]], W - 0.1, PAINT); // roof deflector
  box(b, [-W / 2 + 0.12, W / 2 - 0.12], [1.75, 2.75], [f - 0.02, f + 0.02], GLASS); // windscreen
  box(b, [-W / 2 - 0.01, W / 2 + 0.01], [1.75, 2.6], [f + 0.25, f + 1.2], GLASS); // door windows
  box(b, [-W / 2 + 0.05, W / 2 - 0.05], [0.4, 0.6], [f - 0.05, f + 0.05], DARK); // front bumper
  box(b, [-W / 2 + 0.25, W / 2 - 0.25], [0.5, 1.05], [cabEnd, r - 0.2], DARK); // chassis: the gap behind the cab
  for (const s of [-1, 1]) box(b, s < 0 ? [-W / 2 - 0.22, -W / 2] : [W / 2, W / 2 + 0.22], [1.6, 2.3], [f + 0.15, f + 0.25], DARK); // mirrors
  box(t, [-W / 2, W / 2], [1.15, H], [cabEnd + 0.45, r], PAINT); // the trailer (its own paint)
  box(b, [-W / 2 + 0.1, W / 2 - 0.1], [0.45, 0.58], [r - 0.08, r + 0.02], TRIM); // underrun guard
  return {
    body: finish(b), trailer: finish(t),
    axles: [[f + 1.35, 0.5], [f + 3.6, 0.5], [r - 3.9, 0.5], [r - 2.6, 0.5], [r - 1.3, 0.5]],
    lamps: { rearY: 0.9, rearZ: r + 0.03, frontY: 0.75, frontZ: f - 0.06, centreBrake: null },
    silhouette: [[f, 0.55], [r, 0.55], [r, H], [cabEnd + 0.45, H], [cabEnd + 0.45, 1.15], [cabEnd, 1.15], [cabEnd, H - 0.1], [f + 0.9, H - 0.25], [f + 0.35, cabTop], [f, cabTop]],
  };
}

function bus(L, W, H) {
  const b = parts(), f = -L / 2, r = L / 2;
  const profile = [[f, 0.35], [r, 0.35], [r, H - 0.1], [r - 0.2, H], [f + 0.3, H], [f, H - 0.3]];
  prism(b, profile, W, PAINT);
  box(b, [-W / 2 - 0.01, W / 2 + 0.01], [1.3, 2.55], [f + 0.3, r - 0.5], GLASS); // the window band
  box(b, [-W / 2 + 0.1, W / 2 - 0.1], [0.95, 2.8], [f - 0.02, f + 0.02], GLASS); // windscreen
  box(b, [-W / 2 + 0.3, W / 2 - 0.3], [1.9, 2.6], [r - 0.01, r + 0.02], GLASS); // rear window
  box(b, [-W / 2, W / 2], [0.3, 0.55], [r - 0.04, r + 0.05], DARK);
  for (const s of [-1, 1]) box(b, s < 0 ? [-W / 2 - 0.25, -W / 2] : [W / 2, W / 2 + 0.25], [2.1, 2.6], [f - 0.3, f - 0.2], DARK);
  return {
    body: finish(b), axles: [[f + 2.7, 0.5], [r - 3.1, 0.5]],
    lamps: { rearY: 1.0, rearZ: r + 0.05, frontY: 0.75, frontZ: f - 0.03, centreBrake: [0, H - 0.15, r + 0.01] },
    silhouette: profile,
  };
}

const BUILDERS = { car, sports_car: sportsCar, van, truck, bus };

// The model of each type at its nominal size: { body, trailer?, axles, lamps, silhouette, shape }.
export function buildModels() {
  const out = {};
  for (const [name, s] of Object.entries(TYPE_SHAPES)) out[name] = { ...BUILDERS[name](s.length_m, s.width_m, s.height_m), shape: s };
  return out;
}

// A wheel of radius 1 and width 1 about the x axis on the vehicle's `side` (-1 left, +1 right): a
// six-sided tyre, its outer rim and a spoke bar across it (so that it is seen to turn); 20
// triangles, as 200 wheels are drawn on every panel and software WebGL pays per vertex.
export function wheelGeometry(side = 1) {
  const w = parts();
  addGeometry(w, new THREE.CylinderGeometry(1, 1, 1, 6, 1, true).rotateZ(Math.PI / 2), [0.012, 0.012, 0.012]);
  addGeometry(w, new THREE.CircleGeometry(0.97, 6).rotateY((side * Math.PI) / 2).translate(side * 0.5, 0, 0), [0.3, 0.31, 0.33]);
  addGeometry(w, new THREE.PlaneGeometry(0.22, 1.3).rotateY((side * Math.PI) / 2).translate(side * 0.51, 0, 0), [0.02, 0.02, 0.022]);
  return finish(w);
}

// A unit box (1 m, centred) with its faces shaded: roadside furniture as instances of it.
export function shadedBox() {
  const b = parts();
  box(b, [-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5], [1, 1, 1]);
  return finish(b);
}

// A tree of height 1 on the ground: a trunk and a faceted crown (instances scale it).
export function treeGeometry() {
  const t = parts();
  addGeometry(t, new THREE.CylinderGeometry(0.012, 0.02, 0.45, 5).translate(0, 0.225, 0), [0.12, 0.08, 0.05]);
  addGeometry(t, new THREE.IcosahedronGeometry(1, 0).scale(0.28, 0.4, 0.28).translate(0, 0.62, 0), [0.05, 0.15, 0.04]);
  return finish(t);
}

// ----- a whole vehicle in one geometry: body, trailer, wheels and lamps; one instance per vehicle.
// A vertex's `part` says what it is: (-1) the body, in the instance's paint; (5) the trailer, in the
// instance's `trailerPaint`; (0, axle y, axle z) a wheel's, turned about that axle by the
// instance's angle; (1) a brake lamp, (2) a left and (3) a right indicator, (4) a headlight, lit as
// the instance's `running` (angle, brake, left lit, right lit) says. Software WebGL pays per
// instance and per draw call, so a vehicle is two instances (itself, its shadow), not twenty.
export const WHEEL_W_M = 0.24;
const LAMP_KINDS = Object.freeze({ body: -1, wheel: 0, brake: 1, left: 2, right: 3, head: 4, trailer: 5 });

export function vehicleGeometry(model) {
  const { shape, axles, lamps: L } = model;
  const w = shape.width_m, pos = [], col = [], part = [];
  const add = (g, kind, ay = 0, az = 0) => {
    const gg = g.index ? g.toNonIndexed() : g;
    const p = gg.attributes.position.array, c = gg.attributes.color ? gg.attributes.color.array : null;
    for (let i = 0; i < p.length; i += 3) {
      pos.push(p[i], p[i + 1], p[i + 2]);
      col.push(c ? c[i] : 1, c ? c[i + 1] : 1, c ? c[i + 2] : 1);
      part.push(kind, ay, az);
    }
  };
  add(model.body, LAMP_KINDS.body);
  if (model.trailer) add(model.trailer, LAMP_KINDS.trailer);
  const wheels = { [-1]: wheelGeometry(-1), 1: wheelGeometry(1) };
  for (const [z, r] of axles) {
    for (const side of [-1, 1]) {
      const g = wheels[side].clone().scale(WHEEL_W_M, r, r).translate(side * (w / 2 - WHEEL_W_M / 2 + 0.02), r, z);
      add(g, LAMP_KINDS.wheel, r, z);
    }
  }
  const quad = (x, y, z, sx, sy, kind) => {
    const g = new THREE.PlaneGeometry(sx, sy);
    if (z < 0) g.rotateY(Math.PI); // a front lamp faces forwards
    add(g.translate(x, y, z), kind);
  };
  for (const side of [-1, 1]) {
    quad(side * (w / 2 - 0.3), L.rearY, L.rearZ, 0.34, 0.16, LAMP_KINDS.brake);
    quad(side * (w / 2 - 0.35), L.frontY, L.frontZ, 0.34, 0.13, LAMP_KINDS.head);
    for (const [y, z] of [[L.rearY, L.rearZ], [L.frontY, L.frontZ]]) quad(side * (w / 2 - 0.07), y, z, 0.12, 0.14, side < 0 ? LAMP_KINDS.left : LAMP_KINDS.right);
  }
  if (L.centreBrake) quad(L.centreBrake[0], L.centreBrake[1], L.centreBrake[2], 0.45, 0.06, LAMP_KINDS.brake);
  return indexed(pos, col, part);
}

// Vertices shared where position, colour and part agree (an index: software WebGL shades a
// shared vertex once; a box's 36 become 24).
function indexed(pos, col, part) {
  const seen = new Map(), P = [], C = [], Q = [], index = [];
  for (let i = 0; i < pos.length / 3; i++) {
    const v = [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2], col[3 * i], col[3 * i + 1], col[3 * i + 2]];
    v.push(...(part ? [part[3 * i], part[3 * i + 1], part[3 * i + 2]] : [0, 0, 0]));
    const key = v.map((x) => x.toFixed(4)).join();
    let k = seen.get(key);
    if (k === undefined) {
      k = P.length / 3;
      seen.set(key, k);
      P.push(v[0], v[1], v[2]); C.push(v[3], v[4], v[5]); Q.push(v[6], v[7], v[8]);
    }
    index.push(k);
  }
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(P, 3));
  g.setAttribute("color", new THREE.Float32BufferAttribute(C, 3));
  if (part) g.setAttribute("part", new THREE.Float32BufferAttribute(Q, 3));
  g.setIndex(index);
  g.computeBoundingSphere();
  return g;
}

const glsl = (hex) => { const c = new THREE.Color(hex); return `vec3(${c.r.toFixed(4)}, ${c.g.toFixed(4)}, ${c.b.toFixed(4)})`; };

// The vehicles' material: unlit (lighting baked in the vertex colours); wheels turned, lamps lit
// and the trailer painted in the vertex shader.
export function vehicleMaterial(lamp) {
  const m = new THREE.MeshBasicMaterial({ vertexColors: true });
  m.customProgramCacheKey = () => "coop-vehicle";
  m.onBeforeCompile = (shader) => {
    shader.vertexShader = shader.vertexShader
      .replace("#include <common>", "#include <common>\nattribute vec3 part;\nattribute vec4 running;\nattribute vec3 trailerPaint;")
      .replace("#include <begin_vertex>", `#include <begin_vertex>
        if (abs(part.x) < 0.5) { // a wheel
          float c = cos(running.x), s = sin(running.x);
          vec2 q = transformed.yz - part.yz;
          transformed.yz = part.yz + vec2(c * q.x - s * q.y, s * q.x + c * q.y);
        }`)
      .replace("#include <color_vertex>", `#include <color_vertex>
        if (part.x > -0.5) vColor.rgb = color.rgb; // the paint is the body's only
        if (part.x > 4.5) vColor.rgb = color.rgb * trailerPaint;
        else if (part.x > 3.5) vColor.rgb = ${glsl(lamp.head)};
        else if (part.x > 2.5) vColor.rgb = mix(${glsl(lamp.indOff)}, ${glsl(lamp.indOn)}, running.w);
        else if (part.x > 1.5) vColor.rgb = mix(${glsl(lamp.indOff)}, ${glsl(lamp.indOn)}, running.z);
        else if (part.x > 0.5) vColor.rgb = mix(${glsl(lamp.brakeOff)}, ${glsl(lamp.brakeOn)}, running.y);`);
  };
  return m;
}
