// The browser twin: the head (GET /head.glb) drawn live from WS /live with three.js.
// Two copies share the geometry: the commanded articulation and the servos' measured twin
// (present positions through the inverse map). Morph weights are the parameter values, by
// name; each hinge node (jaw, gaze) turns by its max_angle times its parameter (face/gltf.py).
// The sliders drive the head over WS /control while held (its hello names the columns and
// their ranges); released, the head hands back to idle. Not held, they show the commanded
// values /live reports.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { createView, screenRect } from './view.js';

const $ = (id) => document.getElementById(id);
const canvas = $('canvas');
const { renderer, scene, camera } = createView(canvas);

// Exposed for tests and curious users: the latest frame, counts, the mouth on screen.
const twin = {
  ready: false, frames: 0, last: null, state: 'connecting', stop: null, error: null, loop: null,
};
window.twin = twin;

const heads = {};      // mode name -> { root, meshes, hinge }
let framing = { target: [0, 0, 0], height: 0.25 };
let spacing = 0.2;
let headWidth = 0.2;
let ranges = {};
let latest = null;

function prepare(root) {
  const meshes = [];
  const hinges = [];  // the jaw, each eye's gaze: rigid rotations by parameter
  root.traverse((node) => {
    if (node.isMesh && node.morphTargetDictionary) meshes.push(node);
    if (node.userData && node.userData.parameter && node.userData.axis) hinges.push(node);
  });
  return { root, meshes, hinges };
}

function apply(head, values) {
  if (!head || !values) return;
  for (const mesh of head.meshes) {
    for (const [name, index] of Object.entries(mesh.morphTargetDictionary)) {
      const v = values[name];
      mesh.morphTargetInfluences[index] = typeof v === 'number' ? v : 0;
    }
  }
  for (const hinge of head.hinges) {
    const h = hinge.userData;
    const v = values[h.parameter];
    const axis = new THREE.Vector3(...h.axis);
    hinge.quaternion.setFromAxisAngle(axis, h.max_angle * (typeof v === 'number' ? v : 0));
  }
}

function mode() { return $('mode').value; }

function layout() {
  const w = canvas.clientWidth, h = canvas.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  const both = mode() === 'both';
  if (heads.commanded) heads.commanded.root.visible = mode() !== 'measured';
  if (heads.measured) heads.measured.root.visible = mode() !== 'commanded';
  if (heads.commanded) heads.commanded.root.position.x = both ? -spacing : 0;
  if (heads.measured) heads.measured.root.position.x = both ? spacing : 0;
  $('label-commanded').style.display = mode() === 'measured' ? 'none' : '';
  $('label-measured').style.display = mode() === 'commanded' ? 'none' : '';
  const [tx, ty, tz] = framing.target;
  const wide = (both ? 2 * spacing + headWidth : headWidth) * 1.1;
  const needH = Math.max(framing.height * 1.25, wide / camera.aspect);
  const dist = needH / 2 / Math.tan((camera.fov * Math.PI) / 360);
  camera.position.set(tx, ty, tz + dist);
  camera.lookAt(tx, ty, tz);
  camera.updateProjectionMatrix();
}

// Screen rectangle (CSS pixels) of the vertices that lip_opening moves: the mouth.
twin.mouthRect = (which) => {
  const head = heads[which];
  const skin = head && head.meshes.find((m) => 'lip_opening' in m.morphTargetDictionary);
  return skin ? screenRect(skin, 'lip_opening', camera, canvas) : null;
};

function servoBars(servos) {
  const box = $('servos');
  for (const [name, [pos, goal, load, temp, ok]] of Object.entries(servos)) {
    let el = document.getElementById('servo-' + name);
    if (!el) {
      el = document.createElement('div');
      el.className = 'servo';
      el.id = 'servo-' + name;
      el.innerHTML = `<div class="name"><span>${name}</span><span class="temp"></span></div>` +
        '<div class="bar"><div class="pos"></div><div class="goal"></div></div>' +
        '<div class="bar load"><div class="pos"></div></div>';
      box.appendChild(el);
    }
    const [lo, hi] = ranges[name] || [0, 4095];
    const frac = (x) => (x === null ? 0 : Math.min(1, Math.max(0, (x - lo) / (hi - lo))));
    el.querySelector('.bar .pos').style.width = `${100 * frac(pos)}%`;
    el.querySelector('.bar .goal').style.left = `${100 * frac(goal)}%`;
    el.querySelector('.bar.load .pos').style.width = `${100 * Math.min(1, Math.abs(load || 0))}%`;
    el.querySelector('.temp').textContent = temp === null ? '' : `${temp} °C`;
    el.classList.toggle('bad', !ok);
  }
}

// The motion loop's health (GET /status "loop"): degraded while many replies fail or
// frames are skipped; the figures are over the window the service says.
function showLoop(loop) {
  if (!loop) return;
  twin.loop = loop;
  const el = $('loop');
  const failed = `${Math.round(100 * loop.read_failure_rate)} % replies failed`;
  const skipped = `${loop.frames_skipped} frames skipped`;
  el.textContent = loop.degraded ? `degraded: ${failed}, ${skipped} (${loop.window_s} s)` : 'ok';
  el.className = loop.degraded ? 'degraded' : '';
}

function showState(state) {
  twin.state = state;
  $('state').textContent = state;
  $('state').className = state;
  $('control-state').classList.toggle('on', state === 'control');
}

function connect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/live`);
  ws.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === 'hello') {
      ranges = msg.ranges || {};
      showState(msg.state);
    } else if (msg.type === 'frame') {
      latest = msg;
      twin.frames += 1;
      twin.last = msg;
      showState(msg.state);
      showSliders(msg.commanded);
      $('phone').textContent = msg.phone || '–';
      $('utterance').textContent = msg.id || '–';
      servoBars(msg.servos);
      showLoop(msg.loop);
    } else if (msg.type === 'status') {
      showState(msg.state);
      servoBars(msg.servos);
      showLoop(msg.loop);
    } else if (msg.type === 'state' || msg.type === 'fault') {
      showState(msg.state || 'fault');
      $('message').textContent = msg.error || '';
    }
  };
  ws.onclose = () => { showState('disconnected'); setTimeout(connect, 1000); };
}

// --- WS /control: one slider per column, streamed while held ---------------------------
const RESEND_MS = 40;  // a held slider is re-sent this often, well inside the service's timeout
const control = { ws: null, hello: null, held: new Set(), sent: 0, errors: [], timer: null };
twin.control = control;

function buildSliders(hello) {
  const box = $('sliders');
  box.textContent = '';
  for (const name of hello.names) {
    const [lo, hi] = hello.ranges[name];
    const row = document.createElement('label');
    row.className = 'slider';
    row.innerHTML = `<span class="name">${name}</span>` +
      `<input type="range" id="slider-${name}" min="${lo}" max="${hi}" step="0.01" value="0">` +
      '<span class="value">0.00</span>';
    const input = row.querySelector('input');
    const hold = () => {
      control.held.add(name);
      row.classList.add('held');
      if (control.timer === null) control.timer = setInterval(sendHeld, RESEND_MS);
    };
    input.addEventListener('pointerdown', hold);
    input.addEventListener('input', () => { hold(); sendHeld(); });
    input.addEventListener('change', () => release(name));
    box.appendChild(row);
  }
}

function sendHeld() {
  const ws = control.ws;
  if (!ws || ws.readyState !== WebSocket.OPEN || control.held.size === 0) return;
  const params = {};
  for (const name of control.held) {
    params[name] = Number($(`slider-${name}`).value);
    $(`slider-${name}`).parentElement.querySelector('.value').textContent = params[name].toFixed(2);
  }
  ws.send(JSON.stringify({ t: performance.now() / 1000, params }));
  control.sent += 1;
}

function release(name) {
  if (!control.held.delete(name)) return;
  $(`slider-${name}`).parentElement.classList.remove('held');
  if (control.held.size > 0) return;
  clearInterval(control.timer);
  control.timer = null;
  if (control.ws && control.ws.readyState === WebSocket.OPEN) {
    control.ws.send(JSON.stringify({ release: true }));
  }
}

function showSliders(values) {
  if (!values) return;
  for (const [name, v] of Object.entries(values)) {
    const input = $(`slider-${name}`);
    if (!input || control.held.has(name) || typeof v !== 'number') continue;
    input.value = v;
    input.parentElement.querySelector('.value').textContent = v.toFixed(2);
  }
}

function controlConnect() {
  const ws = new WebSocket(`${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/control`);
  ws.onmessage = (event) => {
    const msg = JSON.parse(event.data);
    if (msg.type === 'hello') {
      control.hello = msg;
      buildSliders(msg);
      $('control-state').textContent = `speech first, ${msg.timeout_s} s timeout`;
    } else if (msg.type === 'error') {
      control.errors.push(msg.error);
      $('message').textContent = `control: ${msg.error}`;
    }
  };
  ws.onclose = () => { control.ws = null; setTimeout(controlConnect, 1000); };
  control.ws = ws;
}
// A release outside the slider (the pointer left it while dragging) still hands back.
window.addEventListener('pointerup', () => { for (const name of [...control.held]) release(name); });

async function post(path, body) {
  const response = await fetch(path, {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body),
  });
  return { status: response.status, body: await response.json() };
}

$('stop').addEventListener('click', async () => {
  twin.stop = await post('/stop', {});
  $('message').textContent = twin.stop.body.stopped ? `stopped ${twin.stop.body.stopped}` : 'nothing to stop';
});
$('say-form').addEventListener('submit', async (event) => {
  event.preventDefault();
  const text = $('say-text').value || $('say-text').placeholder;
  const r = await post('/say', { text });
  $('message').textContent = r.status === 202 ? `queued ${r.body.id}` : r.body.error;
});
$('mode').value = new URLSearchParams(location.search).get('view') || 'both';
$('mode').addEventListener('change', layout);
window.addEventListener('resize', layout);

new GLTFLoader().load('/head.glb', (gltf) => {
  const root = gltf.scene;
  framing = (root.userData && root.userData.framing) || framing;
  const box = new THREE.Box3().setFromObject(root);
  headWidth = box.max.x - box.min.x;
  spacing = 0.55 * headWidth;
  const measured = root.clone(true);
  heads.commanded = prepare(root);
  heads.measured = prepare(measured);
  scene.add(root, measured);
  layout();
  twin.ready = true;
}, undefined, (err) => { twin.error = String(err); $('message').textContent = `head: ${err}`; });

function draw() {
  if (latest) {
    apply(heads.commanded, latest.commanded);
    apply(heads.measured, latest.measured);
  }
  renderer.render(scene, camera);
  requestAnimationFrame(draw);
}
connect();
controlConnect();
draw();
