// What the head's pages share: the three.js view (renderer, lit scene, camera) and where a
// morph target's moving vertices are on screen (the tests' mouth region).
import * as THREE from 'three';

export function createView(canvas) {
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x30343a);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404048, 1.6));
  const key = new THREE.DirectionalLight(0xffffff, 1.8);
  key.position.set(0.4, 0.6, 1.0);
  scene.add(key);
  const camera = new THREE.PerspectiveCamera(28, 1, 0.01, 10);
  return { renderer, scene, camera };
}

// Screen rectangle (CSS pixels) of the vertices of `mesh` that its morph target `target`
// moves by at least 30 % of its largest offset; null if the mesh has no such target.
export function screenRect(mesh, target, camera, canvas) {
  if (!(target in mesh.morphTargetDictionary)) return null;
  const geo = mesh.geometry;
  const delta = geo.morphAttributes.position[mesh.morphTargetDictionary[target]];
  const pos = geo.attributes.position;
  const len = (i) => Math.hypot(delta.getX(i), delta.getY(i), delta.getZ(i));
  let big = 0;
  for (let i = 0; i < delta.count; i++) big = Math.max(big, len(i));
  const box = { x0: Infinity, y0: Infinity, x1: -Infinity, y1: -Infinity };
  const v = new THREE.Vector3();
  mesh.updateMatrixWorld(true);
  for (let i = 0; i < delta.count; i++) {
    if (len(i) < 0.3 * big) continue;
    v.fromBufferAttribute(pos, i).applyMatrix4(mesh.matrixWorld).project(camera);
    const x = ((v.x + 1) / 2) * canvas.clientWidth, y = ((1 - v.y) / 2) * canvas.clientHeight;
    box.x0 = Math.min(box.x0, x); box.x1 = Math.max(box.x1, x);
    box.y0 = Math.min(box.y0, y); box.y1 = Math.max(box.y1, y);
  }
  const r = canvas.getBoundingClientRect();
  return { x: r.left + box.x0, y: r.top + box.y0, width: box.x1 - box.x0, height: box.y1 - box.y0 };
}
