// The viewer's "Fit a photo" panel (docs/viewer.md): a shipped portrait (GET /api/photos) or a
// local image; MediaPipe's face mesh run in this page (detector/facemesh.js, the same pipeline
// as `adm detect`, on TensorFlow.js's wasm backend, every file served by adm serve); the 468
// landmarks posted to POST /api/fit; the photo drawn with the landmarks, the fitted model's
// projected points and wireframe, and the residuals; the sliders moved to the fitted values.
// State for tests: window.admViewer.fit.

const $ = (id) => document.getElementById(id);

// TensorFlow.js's browser bundles (UMD: they fill window.tf), in load order, and the wasm
// binaries they fetch from the same folder.
const kTfScripts = ['tfjs/tf-core.min.js', 'tfjs/tf-converter.min.js', 'tfjs/tf-backend-wasm.min.js'];

function loadScript(src) {
  return new Promise((resolve, reject) => {
    const s = document.createElement('script');
    s.src = src;
    s.async = false;
    s.onload = resolve;
    s.onerror = () => reject(new Error(`cannot load ${src}`));
    document.head.appendChild(s);
  });
}

async function fetchOk(url, what) {
  const res = await fetch(url);
  if (!res.ok) throw new Error(`${what}: GET ${url}: ${res.status}`);
  return res;
}

let detectorPromise = null;

/// TensorFlow.js on the wasm backend, the detection pipeline and both models, loaded once
/// (shared with the webcam mode).
export function loadDetector() {
  if (!detectorPromise) {
    detectorPromise = (async () => {
      const t0 = performance.now();
      for (const src of kTfScripts) await loadScript(src);
      const tf = window.tf;
      if (!tf || !tf.wasm || !tf.loadGraphModel) throw new Error('TensorFlow.js did not load (tfjs/ missing?)');
      tf.wasm.setWasmPaths(new URL('tfjs/', document.baseURI).href);
      tf.env().set('WASM_HAS_MULTITHREAD_SUPPORT', false);  // one thread: no cross-origin isolation here
      if (!(await tf.setBackend('wasm'))) throw new Error('the TensorFlow.js wasm backend failed to start');
      await tf.ready();
      const mesh = await import('./detector/facemesh.js');
      const files = async (name) => ({
        json: await (await fetchOk(`detector/models/${name}.json`, 'detector model')).text(),
        weights: await (await fetchOk(`detector/models/${name}.bin`, 'detector model')).arrayBuffer(),
      });
      const models = await mesh.loadModels(tf, tf.loadGraphModel,
                                           { blazeface: await files('blazeface'), facemesh: await files('facemesh') });
      return { tf, mesh, models, seconds: (performance.now() - t0) / 1000,
               simd: Boolean(tf.env().getBool('WASM_HAS_SIMD_SUPPORT')) };
    })();
    detectorPromise.catch(() => { detectorPromise = null; });  // a later attempt may work
  }
  return detectorPromise;
}

/// An image (Blob) as {bitmap, width, height, data: RGBA bytes}.
async function decodeImage(blob) {
  const bitmap = await createImageBitmap(blob);
  const { width, height } = bitmap;
  if (!(width > 0 && height > 0)) throw new Error('the image is empty');
  if (width > 8192 || height > 8192) throw new Error(`the image is ${width} x ${height}; at most 8192 per side`);
  const c = document.createElement('canvas');
  c.width = width;
  c.height = height;
  const g = c.getContext('2d', { willReadFrequently: true });
  g.drawImage(bitmap, 0, 0);
  return { bitmap, width, height, data: g.getImageData(0, 0, width, height).data };
}

const round3 = (x) => Math.round(x * 1000) / 1000;

export function initFit({ viewer, setParameters }) {
  const state = {
    available: false,   // the served model has a face variant to fit, and the page the panel
    running: false,
    count: 0,           // fits answered (successes)
    photo: null,        // the name or file name of the image shown
    backend: null,      // 'wasm' once loaded
    simd: null,
    loadSeconds: 0,     // loading TensorFlow.js and the models
    detectMs: 0,        // the detector on the last image
    roundTripMs: 0,     // POST /api/fit
    faces: 0,           // faces the detector found in the last image
    landmarks: null,    // the last request's body (adm-landmarks v1)
    lastResult: null,   // the last POST /api/fit answer
    lastError: null,    // {status, error, field} or {status: 0, error}
    applied: null,      // the parameters set on the sliders by the last fit
    draws: 0,
  };
  viewer.fit = state;

  const select = $('fit-photo'), run = $('fit-run'), status = $('fit-status');
  const pane = $('photo'), canvas = $('fit-canvas');
  let image = null;  // {bitmap, width, height, data, name}
  let answer = null; // the fit drawn over it

  const say = (text, error = false) => {
    status.textContent = text;
    status.classList.toggle('error', error);
  };

  for (const p of viewer.model.photos || []) select.add(new Option(p.name, p.url));
  select.add(new Option('(a local file…)', ''));

  function variantCanFit() {
    const v = viewer.model.variants.find((x) => x.name === viewer.variant);
    return Boolean(v && v.can_fit);
  }

  function variantChanged() {
    state.available = variantCanFit();
    run.disabled = state.running || !state.available;
    select.disabled = !state.available;
    $('fit-file').disabled = !state.available;
    if (!viewer.model.can_fit) say('this model is not a face: only the face can be fitted (adm serve without MODEL)');
    else if (!state.available) say(`'${viewer.variant}' cannot be fitted; choose a face variant`);
    else if (status.classList.contains('error') || !status.textContent) say('');
  }

  // The part of the image shown: the whole of it, or (zoom) a square around the face.
  function viewRect(points) {
    const full = { x: 0, y: 0, w: image.width, h: image.height };
    if (!$('fit-zoom').checked || !points) return full;
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    for (const p of points) {
      if (!p) continue;
      x0 = Math.min(x0, p[0]); x1 = Math.max(x1, p[0]);
      y0 = Math.min(y0, p[1]); y1 = Math.max(y1, p[1]);
    }
    if (!(x1 > x0 && y1 > y0)) return full;
    const side = 1.5 * Math.max(x1 - x0, y1 - y0);
    const w = Math.min(image.width, side), h = Math.min(image.height, side);
    const clamp = (v, lo, hi) => Math.min(hi, Math.max(lo, v));
    return { x: clamp((x0 + x1 - w) / 2, 0, image.width - w), y: clamp((y0 + y1 - h) / 2, 0, image.height - h), w, h };
  }

  function draw() {
    if (!image) return;
    const lmAll = state.landmarks && state.landmarks.image.file === image.name ? state.landmarks.points : null;
    const v = viewRect(lmAll);
    // Canvas pixels per image pixel: the whole image at most 1400 px across, a face crop
    // enlarged to 1000 (so the marks stay legible).
    const s = v.w === image.width && v.h === image.height ? Math.min(1, 1400 / Math.max(v.w, v.h))
      : Math.min(4, 1000 / Math.max(v.w, v.h));
    const w = Math.round(v.w * s), h = Math.round(v.h * s);
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    const g = canvas.getContext('2d');
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.drawImage(image.bitmap, v.x, v.y, v.w, v.h, 0, 0, w, h);
    g.fillStyle = 'rgba(0, 0, 0, 0.25)';  // dim the photo so the marks stand out
    g.fillRect(0, 0, w, h);
    // Image pixels to canvas pixels from here on.
    g.setTransform(s, 0, 0, s, -v.x * s, -v.y * s);
    const lm = lmAll;
    const fitted = answer ? answer.fitted : null;
    const unit = Math.max(1, Math.max(w, h) / 600) / s;  // line widths and dot sizes, in image pixels
    if (fitted && answer.triangles) {
      g.strokeStyle = 'rgba(255, 221, 68, 0.55)';
      g.lineWidth = 0.6 * unit;
      g.beginPath();
      for (const [a, b, c] of answer.triangles) {
        const pa = fitted[a], pb = fitted[b], pc = fitted[c];
        if (!pa || !pb || !pc) continue;
        g.moveTo(pa[0], pa[1]);
        g.lineTo(pb[0], pb[1]);
        g.lineTo(pc[0], pc[1]);
        g.closePath();
      }
      g.stroke();
    }
    const dots = (points, colour, r) => {
      g.fillStyle = colour;
      g.beginPath();
      for (const p of points) {
        if (!p) continue;
        g.moveTo(p[0] + r, p[1]);
        g.arc(p[0], p[1], r, 0, 2 * Math.PI);
      }
      g.fill();
    };
    if (lm) dots(lm, 'rgba(51, 255, 51, 0.9)', 1.3 * unit);
    if (fitted) dots(fitted, 'rgba(34, 153, 255, 0.95)', 1.1 * unit);
    if (fitted && lm) {  // on top: a residual is often shorter than a dot is wide
      g.strokeStyle = 'rgba(255, 102, 51, 0.95)';
      g.lineWidth = 1.2 * unit;
      g.beginPath();
      lm.forEach((p, i) => {
        if (!p || !fitted[i]) return;
        g.moveTo(p[0], p[1]);
        g.lineTo(fitted[i][0], fitted[i][1]);
      });
      g.stroke();
    }
    state.draws++;
  }

  function showImage(img) {
    image = img;
    answer = null;
    pane.hidden = false;
    draw();
  }

  function showStats(a) {
    const r = a.residuals, p = a.pose;
    $('fit-stat-landmarks').textContent = `${a.landmarks_used} of 468`;
    $('fit-stat-rms').textContent = `${r.rms.toFixed(2)} px`;
    $('fit-stat-nme').textContent = `${(100 * r.nme).toFixed(2)} %`;
    $('fit-stat-angles').textContent = `${p.yaw.toFixed(1)}° / ${p.pitch.toFixed(1)}° / ${p.roll.toFixed(1)}°`;
    $('fit-stat-focal').textContent = a.camera ? `${a.camera.focal.toFixed(0)} px (${a.camera.vertical_fov_degrees.toFixed(0)}°)` : '–';
    $('fit-stat-detect').textContent = `${state.detectMs.toFixed(0)} ms`;
    $('fit-stat-fit').textContent = `${(a.solver.seconds * 1e3).toFixed(0)} ms, ${a.solver.iterations} it.`;
  }

  async function fitImage(img) {
    const d = await loadDetector();
    state.backend = d.tf.getBackend();
    state.simd = d.simd;
    state.loadSeconds = d.seconds;
    say('detecting the face…');
    const t0 = performance.now();
    const r = await d.mesh.detect(d.tf, d.models, { width: img.width, height: img.height, data: img.data });
    state.detectMs = performance.now() - t0;
    state.faces = r.faces;
    if (!r.points) throw new Error('no face found in the image');
    const body = {
      format: 'adm-landmarks', version: 1, scheme: 'mediapipe-468', units: 'px',
      image: { width: img.width, height: img.height, file: img.name },
      detector: d.mesh.NAME, faces: r.faces, box: r.box.map(round3), score: round3(r.score),
      points: r.points.map((p) => p.map(round3)),
    };
    state.landmarks = body;
    draw();
    say('fitting…');
    const t1 = performance.now();
    const res = await fetch(`api/fit?variant=${encodeURIComponent(viewer.variant)}`, {
      method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    const text = await res.text();
    state.roundTripMs = performance.now() - t1;
    let json = null;
    try { json = JSON.parse(text); } catch { /* not JSON */ }
    if (!res.ok) {
      state.lastError = { status: res.status, ...(json || { error: text }) };
      const e = new Error(`${res.status}: ${json ? json.error : text}`);
      e.answered = true;  // lastError holds the server's answer
      throw e;
    }
    answer = json;
    state.lastResult = json;
    state.lastError = null;
    draw();
    showStats(json);
    state.applied = {};
    for (const p of viewer.model.variants.find((v) => v.name === viewer.variant).parameters)
      if (p.name in json.parameters) state.applied[p.name] = json.parameters[p.name];
    setParameters(json.parameters);
    $('fit-controls').scrollIntoView({ block: 'nearest' });
    state.count++;
    say(`fitted '${json.variant}' to ${img.name}${json.solver.converged ? '' : ' (the solver did not converge)'}; ` +
        `round trip ${state.roundTripMs.toFixed(0)} ms`);
  }

  async function go(getImage) {
    if (state.running || !state.available) return;
    state.running = true;
    run.disabled = true;
    try {
      say('loading the image…');
      const img = await getImage();
      showImage(img);
      state.photo = img.name;
      if (!detectorPromise) say('loading the detector (TensorFlow.js, wasm)…');
      await fitImage(img);
    } catch (e) {
      if (!e.answered) state.lastError = { status: 0, error: String(e.message || e) };
      say(String(e.message || e), true);
    } finally {
      state.running = false;
      run.disabled = !state.available;
    }
  }

  const fromUrl = (url, name) => async () => {
    const res = await fetchOk(url, 'photo');
    return { ...(await decodeImage(await res.blob())), name };
  };
  const fromFile = (file) => async () => ({ ...(await decodeImage(file)), name: file.name });

  run.addEventListener('click', () => {
    const opt = select.selectedOptions[0];
    if (!opt || !opt.value) { $('fit-file').click(); return; }
    go(fromUrl(opt.value, opt.textContent));
  });
  $('fit-file').addEventListener('change', (e) => {
    const file = e.target.files && e.target.files[0];
    if (file) go(fromFile(file));
    e.target.value = '';
  });
  for (const target of [$('fit-drop'), pane]) {
    target.addEventListener('dragover', (e) => { e.preventDefault(); target.classList.add('dragover'); });
    target.addEventListener('dragleave', () => target.classList.remove('dragover'));
    target.addEventListener('drop', (e) => {
      e.preventDefault();
      target.classList.remove('dragover');
      const file = [...(e.dataTransfer.files || [])].find((f) => f.type.startsWith('image/'));
      if (file) go(fromFile(file));
      else say('drop an image file (PNG, JPEG, …)', true);
    });
  }
  $('fit-close').addEventListener('click', () => { pane.hidden = true; });
  $('fit-zoom').addEventListener('change', draw);
  canvas.addEventListener('click', () => { $('fit-zoom').checked = !$('fit-zoom').checked; draw(); });

  return { variantChanged, state };
}
