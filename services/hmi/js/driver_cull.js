// Per-panel culling of the driver world's instanced meshes. Each mesh holds every instance of its
// kind (all vehicles of a type, all trees, ...), and three.js draws an instanced mesh whole or not
// at all; with three panels each panel drew every instance, though a side panel sees few of the
// vehicles ahead and no panel those behind the ego. Software WebGL pays per instance drawn, seen or
// not, so before each panel's render every instanced mesh under `root` is given only the instances
// whose bounding sphere meets that panel's frustum, nearest first; after the last panel each gets
// its own again.
//
// The modules keep writing their instances as before (setMatrixAt, their instanced attributes):
// those arrays stay theirs. A panel draws from spare arrays of the same size, filled with the
// instances it sees; only those cross to the GPU.
import * as THREE from "three";

export function createPanelCulling(root) {
  const frustum = new THREE.Frustum(), viewProj = new THREE.Matrix4(), inst = new THREE.Matrix4(), sphere = new THREE.Sphere();
  const spares = new WeakMap(); // attribute -> its spare array
  const eye = new THREE.Vector3(), seen = [];
  let held = null; // [{ mesh, count, visible, attrs: [[attribute, its own array]] }] while panels are drawn

  function instancedMeshes() {
    const out = [];
    root.traverseVisible((o) => { if (o.isInstancedMesh && o.count > 0) out.push(o); });
    return out;
  }

  function attributesOf(mesh) {
    const out = [mesh.instanceMatrix];
    if (mesh.instanceColor) out.push(mesh.instanceColor);
    for (const a of Object.values(mesh.geometry.attributes)) if (a.isInstancedBufferAttribute) out.push(a);
    return out;
  }

  // Before a panel is rendered with `camera` (its matrices up to date).
  function cull(camera) {
    if (!root.visible) return;
    if (!held) {
      held = instancedMeshes().map((mesh) => ({ mesh, count: mesh.count, visible: mesh.visible, attrs: attributesOf(mesh).map((a) => [a, a.array]) }));
      for (const h of held) {
        if (!h.mesh.geometry.boundingSphere) h.mesh.geometry.computeBoundingSphere();
        for (const [a, own] of h.attrs) if (!spares.has(a)) spares.set(a, new own.constructor(own.length));
      }
    }
    frustum.setFromProjectionMatrix(viewProj.multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse));
    eye.setFromMatrixPosition(camera.matrixWorld);
    for (const h of held) {
      const { mesh } = h, own = h.attrs[0][1], bound = mesh.geometry.boundingSphere;
      seen.length = 0;
      for (let i = 0; i < h.count; i++) {
        inst.fromArray(own, i * 16).premultiply(mesh.matrixWorld);
        sphere.copy(bound).applyMatrix4(inst);
        if (frustum.intersectsSphere(sphere)) seen.push([sphere.center.distanceToSquared(eye), i]);
      }
      seen.sort((p, q) => p[0] - q[0]); // nearest first: what they hide fails the depth test unshaded
      const k = seen.length;
      for (let j = 0; j < k; j++) {
        const i = seen[j][1];
        for (const [a, src] of h.attrs) {
          const n = a.itemSize;
          spares.get(a).set(src.subarray(i * n, (i + 1) * n), j * n);
        }
      }
      mesh.count = k;
      mesh.visible = k > 0; // no draw call, and nothing uploaded, for a kind this panel does not see
      for (const [a] of h.attrs) {
        a.array = spares.get(a);
        if (k === 0) continue;
        a.clearUpdateRanges();
        a.addUpdateRange(0, k * a.itemSize); // (a range of 0 would upload the whole array)
        a.needsUpdate = true;
      }
    }
  }

  // After the last panel: each mesh its own instances again (nothing uploaded: the next panel culls anew).
  function restore() {
    if (!held) return;
    for (const h of held) {
      h.mesh.count = h.count;
      h.mesh.visible = h.visible;
      for (const [a, own] of h.attrs) a.array = own;
    }
    held = null;
  }

  return { cull, restore };
}
