// The adm viewer: sliders for a deformable model's parameters and its refinement criterion,
// the adapted mesh from POST /api/adapt drawn with three.js (served by adm serve itself).
// State for tests and scripts: window.admViewer (docs/viewer.md).
import * as THREE from './three.module.js';
import { initFit, loadDetector } from './fit.js';
import { initWebcam } from './webcam.js';

const $ = (id) => document.getElementById(id);

const viewer = {
  ready: false,          // the model description is loaded and the first mesh drawn
  requestCount: 0,       // POST /api/adapt sent
  responseCount: 0,      // answers received (meshes and errors)
  inFlight: false,
  lastStats: null,       // the stats JSON of the last mesh
  lastError: null,       // {status, error, field} of the last refused request, or null
  meshVersion: 0,        // +1 per mesh drawn
  positionsChecksum: 0,  // FNV-1a of the last mesh's float32 positions
  lastRoundTripMs: 0,
  strategy: null,
  variant: null,
  params: {},
  thresholds: {},
  model: null,           // GET /api/model
  renders: 0,
  fit: null,             // the "Fit a photo" panel's state (fit.js)
  webcam: null,          // the webcam mode's state (webcam.js)
  mesh: null,            // the last mesh decoded: {stats, positions, normals, uv, colors, indices, uvPositions}
  budget: 0,             // faces asked for (0: off, the thresholds decide)
  lastCamera: null,      // {pose, camera} sent with the last request (the server's convention)
  // The orbit camera: {target: [x, y, z], radius, azimuth, elevation} (model units, radians).
  getOrbit: () => ({ target: orbit.target.toArray(), radius: orbit.radius, azimuth: orbit.azimuth,
                     elevation: orbit.elevation }),
  // Moves the orbit camera (any of the members above), as a drag or the wheel would.
  setOrbit: (o) => {
    if (o.target) orbit.target.fromArray(o.target);
    for (const k of ['radius', 'azimuth', 'elevation']) if (Number.isFinite(o[k])) orbit[k] = o[k];
    cameraMoved();
  },
  setBudget: null,       // (faces) moves the budget slider (0: off) and re-adapts
  // The canvas pixel (x right, y down, in the canvas's own pixels) where the camera shows the
  // model point (x, y, z), as drawn in the last frame.
  project: (x, y, z) => {
    const p = new THREE.Vector3(x, y, z).project(camera);
    const c = renderer.domElement;
    return [(p.x + 1) / 2 * c.width, (1 - p.y) / 2 * c.height];
  },
};
window.admViewer = viewer;

// ---- scene ----------------------------------------------------------------------------------

const container = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
renderer.setClearColor(0xffffff, 1);
container.appendChild(renderer.domElement);
const scene = new THREE.Scene();
const camera = new THREE.PerspectiveCamera(35, 1, 0.001, 1000);
scene.add(new THREE.HemisphereLight(0xffffff, 0x444450, 1.4));
const key = new THREE.DirectionalLight(0xffffff, 1.6);
key.position.set(0.6, 0.8, 1.0);
camera.add(key);
scene.add(camera);

// Vertex colours multiply the colour or the texture: white on the mesh, dark in a face's mouth.
const shaded = new THREE.MeshStandardMaterial({ color: 0xc9b7a4, roughness: 0.75, metalness: 0, side: THREE.DoubleSide,
                                                vertexColors: true,
                                                polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1 });
const flat = new THREE.MeshBasicMaterial({ color: 0xe8e2da, side: THREE.DoubleSide,
                                           polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1 });
const wire = new THREE.MeshBasicMaterial({ color: 0x1f2a38, wireframe: true, transparent: true, opacity: 0.35 });
const surface = new THREE.Mesh(new THREE.BufferGeometry(), shaded);
// The wireframe and the (u,v) view show the mesh's own triangles (the first stats.faces), not
// those that close a face's eyes and line its mouth.
const wireframe = new THREE.Mesh(new THREE.BufferGeometry(), wire);
scene.add(surface, wireframe);

let mesh = null;       // {positions, normals, uv, colors, uvPositions, indices, stats}
let texture = null;    // the variant's THREE.Texture
const orbit = { target: new THREE.Vector3(), radius: 1, azimuth: 0, elevation: 0.35 };
let framedFor = null;  // what the camera was framed on: 'variant:...'/'uv'

let renderQueued = false;
function render() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(() => {
    renderQueued = false;
    const w = container.clientWidth, h = container.clientHeight;
    if (renderer.domElement.width !== Math.floor(w * renderer.getPixelRatio()) ||
        renderer.domElement.height !== Math.floor(h * renderer.getPixelRatio())) {
      const before = fitDistance(1);
      renderer.setSize(w, h, false);
      camera.aspect = w / Math.max(h, 1);
      camera.updateProjectionMatrix();
      if (framedFor !== null) orbit.radius *= fitDistance(1) / before;  // keep the framing (and the zoom)
      if (needsCamera() && !$('uvview').checked && viewer.ready) requestAdapt();  // a new viewport
    }
    placeCamera();
    renderer.render(scene, camera);
    viewer.renders++;
  });
}
window.addEventListener('resize', render);
new ResizeObserver(render).observe(container);  // the photo pane opening or closing beside it

function placeCamera() {
  const { target, radius, azimuth, elevation } = orbit;
  camera.position.set(target.x + radius * Math.cos(elevation) * Math.sin(azimuth),
                      target.y + radius * Math.sin(elevation),
                      target.z + radius * Math.cos(elevation) * Math.cos(azimuth));
  camera.near = radius / 100;
  camera.far = radius * 100;
  camera.updateProjectionMatrix();
  camera.lookAt(target);
}

// The camera as adm serve takes it (POST /api/adapt's "pose" and "camera", docs/viewer.md): the
// mesh is drawn untransformed, so the scene's coordinates are the model's and the view matrix
// (matrixWorldInverse: OpenGL camera coordinates, as the server's) is R and t; the pinhole is
// three.js's vertical field of view over the canvas, in CSS pixels, principal point at its
// centre. In the (u,v) view the last 3D camera is sent (the mesh adapted is the 3D one).
let modelCamera = null;
function viewCamera() {
  if ($('uvview').checked && modelCamera) return modelCamera;
  let w = Math.max(1, container.clientWidth), h = Math.max(1, container.clientHeight);
  const shrink = Math.min(1, 8192 / Math.max(w, h));  // the server takes viewports up to 8192 px
  w = Math.max(1, Math.round(w * shrink));
  h = Math.max(1, Math.round(h * shrink));
  placeCamera();  // (R and t do not depend on the aspect ratio, which render() keeps)
  camera.updateMatrixWorld(true);  // and matrixWorldInverse
  const e = camera.matrixWorldInverse.elements;  // column-major
  const focal = (h / 2) / Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2);
  const c = {
    pose: { rotation: [[e[0], e[4], e[8]], [e[1], e[5], e[9]], [e[2], e[6], e[10]]], translation: [e[12], e[13], e[14]] },
    camera: { focal, cx: w / 2, cy: h / 2, width: w, height: h, near: camera.near },
  };
  if (!$('uvview').checked) modelCamera = c;
  return c;
}

function needsCamera() {
  const s = viewer.model && viewer.model.strategies.find((x) => x.name === viewer.strategy);
  return Boolean(s && s.needs_camera);
}

// The orbit camera moved (a drag, the wheel, a resize, a script): redraw, and for a
// view-dependent strategy re-adapt (one request in flight: moves meanwhile coalesce, the latest
// camera is sent when the answer comes).
function cameraMoved() {
  render();
  if (needsCamera() && !$('uvview').checked && viewer.ready) requestAdapt();
}

// The distance at which a sphere of radius r fills the view, across its narrower side.
function fitDistance(r) {
  const half = THREE.MathUtils.degToRad(camera.fov / 2);
  const narrow = Math.min(half, Math.atan(Math.tan(half) * Math.min(camera.aspect, 1e6)));
  return r / Math.sin(narrow) * 1.05;
}

function frame(geometry, elevation) {
  geometry.computeBoundingSphere();
  const s = geometry.boundingSphere;
  orbit.target.copy(s.center);
  orbit.radius = fitDistance(Math.max(s.radius, 1e-6));
  orbit.azimuth = 0;
  orbit.elevation = elevation;
}

// Drag to orbit, wheel to zoom (the (u,v) view only pans and zooms).
let drag = null;
renderer.domElement.addEventListener('pointerdown', (e) => {
  drag = { x: e.clientX, y: e.clientY };
  renderer.domElement.setPointerCapture(e.pointerId);
});
renderer.domElement.addEventListener('pointermove', (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag = { x: e.clientX, y: e.clientY };
  if ($('uvview').checked) {
    const k = orbit.radius / container.clientHeight;
    orbit.target.x -= dx * k;
    orbit.target.y += dy * k;
  } else {
    orbit.azimuth -= dx * 0.01;
    orbit.elevation = THREE.MathUtils.clamp(orbit.elevation + dy * 0.01, -1.5, 1.5);
  }
  cameraMoved();
});
renderer.domElement.addEventListener('pointerup', () => { drag = null; });
renderer.domElement.addEventListener('wheel', (e) => {
  e.preventDefault();
  orbit.radius *= Math.exp(e.deltaY * 0.001);
  cameraMoved();
}, { passive: false });

// Double-click a point of the surface to orbit (and zoom) around it.
const raycaster = new THREE.Raycaster();
renderer.domElement.addEventListener('dblclick', (e) => {
  if ($('uvview').checked || !mesh) return;
  const r = renderer.domElement.getBoundingClientRect();
  raycaster.setFromCamera(new THREE.Vector2((e.clientX - r.left) / r.width * 2 - 1,
                                            1 - (e.clientY - r.top) / r.height * 2), camera);
  const hit = raycaster.intersectObject(surface, false)[0];
  if (!hit) return;
  // Keep the camera where it is: the new target at the same distance along the view.
  orbit.radius = camera.position.distanceTo(hit.point);
  const d = camera.position.clone().sub(hit.point).normalize();
  orbit.target.copy(hit.point);
  orbit.elevation = Math.asin(THREE.MathUtils.clamp(d.y, -1, 1));
  orbit.azimuth = Math.atan2(d.x, d.z);
  cameraMoved();
});

// ---- the mesh -------------------------------------------------------------------------------

function decodeMesh(buffer) {
  const view = new DataView(buffer);
  const magic = String.fromCharCode(...new Uint8Array(buffer, 0, 4));
  if (magic !== 'ADMM') throw new Error(`not an adm mesh (magic '${magic}')`);
  const version = view.getUint32(4, true);
  if (version !== 2) throw new Error(`mesh format version ${version}, this page reads 2`);
  const nv = view.getUint32(8, true), nf = view.getUint32(12, true), statsBytes = view.getUint32(16, true);
  const stats = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 20, statsBytes)));
  let offset = 20 + statsBytes;
  const take = (Type, n) => { const a = new Type(buffer, offset, n); offset += 4 * n; return a; };
  const positions = take(Float32Array, 3 * nv), normals = take(Float32Array, 3 * nv), uv = take(Float32Array, 2 * nv);
  const colors = take(Float32Array, 3 * nv);
  const indices = take(Uint32Array, 3 * nf);
  if (offset !== buffer.byteLength) throw new Error(`mesh of ${buffer.byteLength} bytes, expected ${offset}`);
  return { stats, positions, normals, uv, colors, indices };
}

function checksum(floats) {
  const words = new Uint32Array(floats.buffer, floats.byteOffset, floats.length);
  let h = 0x811c9dc5;
  for (let i = 0; i < words.length; ++i) {
    h ^= words[i];
    h = Math.imul(h, 0x01000193) >>> 0;
  }
  return h >>> 0;
}

function showMesh(m) {
  const uvPositions = new Float32Array(m.uv.length / 2 * 3);
  for (let i = 0, n = m.uv.length / 2; i < n; ++i) {
    uvPositions[3 * i] = m.uv[2 * i];
    uvPositions[3 * i + 1] = m.uv[2 * i + 1];
  }
  mesh = { ...m, uvPositions };
  const old = [surface.geometry, wireframe.geometry];
  const g = new THREE.BufferGeometry();
  g.setAttribute('position', new THREE.BufferAttribute($('uvview').checked ? uvPositions : m.positions, 3));
  g.setAttribute('normal', new THREE.BufferAttribute(m.normals, 3));
  g.setAttribute('uv', new THREE.BufferAttribute(m.uv, 2));
  g.setAttribute('color', new THREE.BufferAttribute(m.colors, 3));
  g.setIndex(new THREE.BufferAttribute(m.indices, 1));
  const w = new THREE.BufferGeometry();  // the same arrays, the mesh's own triangles
  for (const name of ['position', 'normal', 'uv']) w.setAttribute(name, g.getAttribute(name));
  w.setIndex(g.getIndex());
  w.setDrawRange(0, 3 * m.stats.faces);
  surface.geometry = g;
  wireframe.geometry = w;
  setSurfaceRange();
  for (const o of old) o.dispose();
  const want = $('uvview').checked ? 'uv' : `variant:${viewer.variant}`;
  if (framedFor !== want) {
    frame(g, $('uvview').checked ? 0 : 0.35);
    framedFor = want;
    if (!$('uvview').checked) cameraMoved();  // a view-dependent mesh for the framed camera
  }
  viewer.mesh = mesh;
  viewer.lastStats = m.stats;
  viewer.positionsChecksum = checksum(m.positions);
  viewer.meshVersion++;
  const s = m.stats;
  $('stat-vertices').textContent = s.vertices.toLocaleString('en');
  $('stat-faces').textContent = s.faces.toLocaleString('en') + (s.budget ? ` (budget ${s.budget.toLocaleString('en')})` : '');
  $('stat-level').textContent = s.max_level;
  $('stat-seconds').textContent = `${(s.seconds * 1e3).toFixed(1)} ms`;
  $('stat-ops').textContent = `${s.splits} / ${s.welds}`;
  $('stat-stop').textContent = s.stop;
  render();
}

// The (u,v) view draws the mesh's own triangles; the 3D view the whole surface.
function setSurfaceRange() {
  surface.geometry.setDrawRange(0, $('uvview').checked && mesh ? 3 * mesh.stats.faces : Infinity);
}

function applyView() {
  const uvView = $('uvview').checked;
  const textured = $('texture').checked && texture !== null;
  shaded.map = textured ? texture : null;
  flat.map = textured ? texture : null;
  shaded.color.set(textured ? 0xffffff : 0xc9b7a4);
  flat.color.set(textured ? 0xffffff : 0xe8e2da);
  shaded.needsUpdate = flat.needsUpdate = true;
  surface.material = uvView ? flat : shaded;
  wireframe.visible = $('wireframe').checked;
  if (mesh) {
    const position = new THREE.BufferAttribute(uvView ? mesh.uvPositions : mesh.positions, 3);
    surface.geometry.setAttribute('position', position);
    wireframe.geometry.setAttribute('position', position);
    setSurfaceRange();
    const want = uvView ? 'uv' : `variant:${viewer.variant}`;
    if (framedFor !== want) {
      frame(surface.geometry, uvView ? 0 : 0.35);
      framedFor = want;
      if (!uvView) cameraMoved();  // back in 3D, framed anew: a view-dependent mesh for this camera
    }
  }
  render();
}
for (const id of ['wireframe', 'texture', 'uvview']) $(id).addEventListener('change', applyView);

// ---- requests: at most one in flight, the latest settings win ------------------------------

let pending = false;

// The members of a request (POST /api/adapt, and the webcam's POST /api/track) beyond the
// settings: the budget, if one is set, and the camera, which every strategy gets and the
// view-dependent ones use.
function budgetAndCamera() {
  const extra = viewCamera();
  if (viewer.budget > 0) {
    // At least the base's faces (known from the first mesh), at most the server's cap.
    const base = viewer.lastStats ? viewer.lastStats.base_faces || 0 : 0;
    extra.budget = Math.min(viewer.model.caps.max_faces, Math.max(viewer.budget, base));
  }
  viewer.lastCamera = { pose: extra.pose, camera: extra.camera };
  return extra;
}

function requestAdapt() {
  pending = true;
  if (!viewer.inFlight) pump();
}

async function pump() {
  viewer.inFlight = true;
  $('busy').style.visibility = 'visible';
  while (pending) {
    pending = false;
    const body = { variant: viewer.variant, strategy: viewer.strategy, params: { ...viewer.params },
                   thresholds: { ...viewer.thresholds } };
    Object.assign(body, budgetAndCamera());
    viewer.requestCount++;
    const t0 = performance.now();
    try {
      const res = await fetch('api/adapt', { method: 'POST', headers: { 'Content-Type': 'application/json' },
                                             body: JSON.stringify(body) });
      const buffer = await res.arrayBuffer();
      viewer.responseCount++;
      if (!res.ok) {
        let answer = {};
        try { answer = JSON.parse(new TextDecoder().decode(buffer)); } catch { /* not JSON */ }
        viewer.lastError = { status: res.status, ...answer };
        $('error').textContent = `${res.status}: ${answer.error || res.statusText}`;
        continue;
      }
      const m = decodeMesh(buffer);
      viewer.lastRoundTripMs = performance.now() - t0;
      $('stat-roundtrip').textContent = `${viewer.lastRoundTripMs.toFixed(1)} ms`;
      viewer.lastError = null;
      $('error').textContent = '';
      showMesh(m);
    } catch (e) {
      viewer.lastError = { status: 0, error: String(e) };
      $('error').textContent = String(e);
    }
  }
  viewer.inFlight = false;
  $('busy').style.visibility = 'hidden';
}

// ---- controls -------------------------------------------------------------------------------

const kSteps = 1000;

function formatValue(x) {
  if (x === 0) return '0';
  const a = Math.abs(x);
  return a >= 100 ? x.toFixed(0) : a >= 0.01 ? x.toFixed(3) : x.toExponential(1);
}

// A slider over [min, max]: linear, integer, or logarithmic from log_min (position 0 is min).
function slider(parent, spec, value, onChange, dataKey) {
  const label = document.createElement('label');
  label.className = 'slider';
  label.title = spec.description || '';
  const name = document.createElement('span');
  name.textContent = spec.unit && spec.unit !== 'diagonal' ? `${spec.name} (${spec.unit})` : spec.name;
  const out = document.createElement('output');
  const input = document.createElement('input');
  input.type = 'range';
  input.dataset[dataKey] = spec.name;
  const log = spec.log_min > 0;
  const span = Math.log(spec.max / (spec.log_min || 1));
  const toValue = (s) => {
    if (log) return s <= 0 ? spec.min : Math.min(spec.max, spec.log_min * Math.exp(span * s / kSteps));
    return spec.integer ? s : Math.min(spec.max, Math.max(spec.min, spec.min + (spec.max - spec.min) * s / kSteps));
  };
  const toPosition = (x) => {
    if (log) return x <= spec.log_min ? (x > 0 ? 1 : 0) : Math.round(kSteps * Math.log(x / spec.log_min) / span);
    return spec.integer ? x : Math.round(kSteps * (x - spec.min) / (spec.max - spec.min || 1));
  };
  if (spec.integer && !log) {
    input.min = spec.min; input.max = spec.max; input.step = 1;
  } else {
    input.min = 0; input.max = kSteps; input.step = 1;
  }
  input.value = toPosition(value);
  out.textContent = formatValue(value);
  input.addEventListener('input', () => {
    const x = toValue(Number(input.value));
    out.textContent = formatValue(x);
    onChange(x);
  });
  label.append(name, out, input);
  parent.appendChild(label);
  // Moves the slider to x without calling onChange (the nearest position; the output shows x).
  return (x) => {
    input.value = toPosition(x);
    out.textContent = formatValue(x);
  };
}

let paramSetters = {};  // parameter name -> moves its slider

// The budget slider: off at the left, then face counts on a log scale up to the server's cap
// (at most 200,000): ROAM's fixed budget, the mesh kept at N - 1 or N faces.
function buildBudget() {
  const box = $('budget');
  box.replaceChildren();
  const hi = Math.min(viewer.model.caps.max_faces, 200000), lo = Math.min(500, hi);
  const label = document.createElement('label');
  label.className = 'slider';
  label.title = 'a fixed number of faces instead of the thresholds (off: the thresholds)';
  const name = document.createElement('span');
  name.textContent = 'budget (faces)';
  const out = document.createElement('output');
  out.id = 'budget-value';
  const input = document.createElement('input');
  input.type = 'range';
  input.id = 'budget-slider';
  input.min = 0; input.max = kSteps; input.step = 1; input.value = 0;
  const toValue = (s) => (s <= 0 ? 0 : Math.round(lo * Math.exp(Math.log(hi / lo) * (s - 1) / (kSteps - 1))));
  const toPosition = (n) => (n <= 0 ? 0 : 1 + Math.round((kSteps - 1) * Math.log(Math.max(n, lo) / lo) / Math.log(hi / lo)));
  const show = (n) => { out.textContent = n > 0 ? n.toLocaleString('en') : 'off'; };
  show(0);
  input.addEventListener('input', () => {
    viewer.budget = toValue(Number(input.value));
    show(viewer.budget);
    requestAdapt();
  });
  viewer.setBudget = (n) => {
    viewer.budget = n > 0 ? Math.min(hi, Math.max(lo, Math.round(n))) : 0;
    input.value = toPosition(viewer.budget);
    show(viewer.budget);
    requestAdapt();
    return viewer.budget;
  };
  label.append(name, out, input);
  box.appendChild(label);
}

// Sets parameters of the current variant (a fit's): the sliders move, the mesh re-adapts.
// Names the variant does not have are ignored; values are clamped to the ranges.
function setParameters(values) {
  const variant = viewer.model.variants.find((v) => v.name === viewer.variant);
  let changed = false;
  for (const p of variant.parameters) {
    if (!(p.name in values) || !Number.isFinite(values[p.name])) continue;
    const x = Math.min(p.max, Math.max(p.min, values[p.name]));
    paramSetters[p.name](x);
    if (viewer.params[p.name] !== x) changed = true;
    viewer.params[p.name] = x;
  }
  if (changed) requestAdapt();
  return changed;
}

// Moves the sliders of the current variant to values (the webcam's tracked expression) without
// a request: the mesh for them came with the values.
function moveSliders(values) {
  const variant = viewer.model.variants.find((v) => v.name === viewer.variant);
  for (const p of variant.parameters) {
    if (!(p.name in values) || !Number.isFinite(values[p.name])) continue;
    const x = Math.min(p.max, Math.max(p.min, values[p.name]));
    paramSetters[p.name](x);
    viewer.params[p.name] = x;
  }
}

function buildParameters() {
  const variant = viewer.model.variants.find((v) => v.name === viewer.variant);
  const box = $('params');
  box.replaceChildren();
  viewer.params = {};
  paramSetters = {};
  for (const p of variant.parameters) {
    viewer.params[p.name] = p.default;
    paramSetters[p.name] = slider(box, p, p.default, (x) => { viewer.params[p.name] = x; requestAdapt(); }, 'param');
  }
  $('texture').disabled = !variant.has_texture;
  $('texture').checked = variant.has_texture;
  texture = null;
  if (variant.has_texture) {
    new THREE.TextureLoader().load(`api/texture/${encodeURIComponent(variant.name)}`, (t) => {
      t.colorSpace = THREE.SRGBColorSpace;
      texture = t;
      applyView();
    });
  }
  applyView();
}

function buildThresholds() {
  const strategy = viewer.model.strategies.find((s) => s.name === viewer.strategy);
  const box = $('thresholds');
  box.replaceChildren();
  viewer.thresholds = {};
  for (const t of strategy.thresholds) {
    viewer.thresholds[t.name] = t.default;
    slider(box, t, t.default, (x) => { viewer.thresholds[t.name] = x; requestAdapt(); }, 'threshold');
  }
}

async function main() {
  const res = await fetch('api/model');
  if (!res.ok) throw new Error(`GET /api/model: ${res.status}`);
  const model = await res.json();
  viewer.model = model;
  for (const v of model.variants) $('variant').add(new Option(v.name, v.name));
  const labels = { view: 'view-dependent', 'contour+view': 'contour + view-dependent' };
  for (const s of model.strategies) $('strategy').add(new Option(labels[s.name] || s.name, s.name));
  viewer.variant = model.variants[0].name;
  viewer.strategy = model.default_strategy;
  $('strategy').value = viewer.strategy;
  const fit = initFit({ viewer, setParameters });
  initWebcam({ viewer, loadDetector, decodeMesh, showMesh, moveSliders, budgetAndCamera });
  $('variant').addEventListener('change', () => {
    viewer.variant = $('variant').value;
    buildParameters();
    fit.variantChanged();
    requestAdapt();
  });
  $('strategy').addEventListener('change', () => {
    viewer.strategy = $('strategy').value;
    buildThresholds();
    requestAdapt();
  });
  buildParameters();
  buildThresholds();
  buildBudget();
  fit.variantChanged();
  requestAdapt();
  while (viewer.inFlight) await new Promise((r) => setTimeout(r, 10));
  viewer.ready = viewer.meshVersion > 0;
}

main().catch((e) => {
  viewer.lastError = { status: 0, error: String(e) };
  $('error').textContent = String(e);
});
