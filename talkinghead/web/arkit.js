// An ARKit avatar test page: the default head with its 52 ARKit morph targets
// (GET /arkit.glb, face/gltf.py with arkit) driven by the `arkit` weights of WS /live?arkit=1
// alone, as any ARKit-driven avatar would be: each mesh's morph target named by an ARKit
// blendshape gets that weight; the project's own parameter targets and hinges stay at rest.
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { createView, screenRect } from './view.js';

const $ = (id) => document.getElementById(id);
const canvas = $('canvas');
const { renderer, scene, camera } = createView(canvas);

// Exposed for tests: frames seen, those with ARKit weights, and the weights last written
// into the meshes' morphTargetInfluences (read back from the skin) and the largest jawOpen
// so written, the state.
const arkit = {
  ready: false, frames: 0, arkitFrames: 0, applied: null, peak: 0, names: null,
  state: 'connecting', error: null,
};
window.arkit = arkit;

let meshes = [];
let framing = { target: [0, 0, 0], height: 0.25 };
let latest = null;

function layout() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  const [tx, ty, tz] = framing.target;
  const dist = (framing.height * 1.25) / 2 / Math.tan((camera.fov * Math.PI) / 360);
  camera.position.set(tx, ty, tz + dist);
  camera.lookAt(tx, ty, tz);
  camera.updateProjectionMatrix();
}

// Every ARKit name a mesh carries gets its weight; a name the frame lacks goes to 0.
function apply(weights) {
  for (const mesh of meshes) {
    for (const name of arkit.names) {
      const index = mesh.morphTargetDictionary[name];
      if (index === undefined) continue;
      const v = weights[name];
      mesh.morphTargetInfluences[index] = typeof v === 'number' ? v : 0;
    }
  }
  const skin = meshes.find((m) => m.name === 'skin') || meshes[0];
  if (!skin) return;
  const applied = {};
  for (const name of arkit.names) {
    const index = skin.morphTargetDictionary[name];
    if (index !== undefined) applied[name] = skin.morphTargetInfluences[index];
  }
  arkit.applied = applied;
  arkit.peak = Math.max(arkit.peak, applied.jawOpen || 0);
}

// Screen rectangle (CSS pixels) of the skin vertices jawOpen moves most: the mouth and chin.
arkit.mouthRect = () => {
  const skin = meshes.find((m) => m.name === 'skin');
  return skin ? screenRect(skin, 'jawOpen', camera, canvas) : null;
};

function showWeights(weights) {
  const top = Object.entries(weights).filter(([, v]) => v > 0.01).sort((a, b) => b[1] - a[1]);
  $('weights').textContent = top.slice(0, 8).map(([n, v]) => `${n} ${v.toFixed(2)}`).join(' · ') || '–';
  $('jawOpen').textContent = (weights.jawOpen || 0).toFixed(3);
}

function connect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/live?arkit=1`);
  ws.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === 'frame') {
      arkit.frames += 1;
      arkit.state = msg.state;
      $('state').textContent = msg.state;
      $('phone').textContent = msg.phone || '–';
      if (msg.arkit) {
        arkit.arkitFrames += 1;
        latest = msg.arkit;
        showWeights(msg.arkit);
      }
    } else if (msg.type === 'hello' || msg.type === 'state' || msg.type === 'fault') {
      arkit.state = msg.state || 'fault';
      $('state').textContent = arkit.state;
      if (msg.error) $('message').textContent = msg.error;
    }
  };
  ws.onclose = () => { arkit.state = 'disconnected'; setTimeout(connect, 1000); };
}

$('say-form').addEventListener('submit', async (event) => {
  event.preventDefault();
  const text = $('say-text').value || $('say-text').placeholder;
  const response = await fetch('/say', {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ text }),
  });
  const body = await response.json();
  $('message').textContent = response.status === 202 ? `queued ${body.id}` : body.error;
});
window.addEventListener('resize', layout);

new GLTFLoader().load('/arkit.glb', (gltf) => {
  const root = gltf.scene;
  const extras = root.userData || {};
  framing = extras.framing || framing;
  arkit.names = (extras.arkit_map && extras.arkit_map.arkit) || [];
  root.traverse((node) => { if (node.isMesh && node.morphTargetDictionary) meshes.push(node); });
  scene.add(root);
  layout();
  arkit.ready = arkit.names.length === 52;
  if (!arkit.ready) arkit.error = `the head carries ${arkit.names.length} ARKit names, not 52`;
}, undefined, (err) => { arkit.error = String(err); $('message').textContent = `head: ${err}`; });

function draw() {
  if (latest && arkit.ready) apply(latest);
  renderer.render(scene, camera);
  requestAnimationFrame(draw);
}
connect();
draw();
