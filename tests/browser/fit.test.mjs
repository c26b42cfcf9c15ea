// The viewer's "Fit a photo" panel and POST /api/fit (docs/viewer.md).
//   - the API without a browser: a good request fits; malformed, unknown-scheme, wrong-count,
//     non-finite and oversized bodies and bad query parameters are refused with a JSON error
//     whose message carries the JSON path; a model that is not a face answers 409; the photos
//     and the detector's files are served with the right types;
//   - the page in headless Chromium: the shipped portraits and a local file, the detector run
//     in the page (the TensorFlow.js wasm backend), the fit, the overlay drawn, the sliders
//     moved to the fitted parameters and the mesh re-adapted for them.
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';

import { canonicalLandmarks, env, launchBrowser, outputDir, postJson, request, startServer } from './support.mjs';

const dataDir = env('ADM_DATA_DIR');

const postFit = (port, body, query = '') => postJson(port, `/api/fit${query}`, body);

// One face server for the API tests and the page (the page's requests change no state the API
// tests look at).
let server;
before(async () => { server = await startServer(); });
after(async () => {
  const { code, signal } = await server.stop('SIGINT');
  assert.equal(signal, null, `adm serve died of ${signal}: ${server.stderr()}`);
  assert.equal(code, 0, server.stderr());
});

describe('POST /api/fit', () => {
  const expectError = async (body, status, field, pattern, query = '?variant=canonical') => {
    const r = await postFit(server.port, body, query);
    const what = typeof body === 'string' ? body.slice(0, 60) : JSON.stringify(body).slice(0, 60);
    assert.equal(r.status, status, `${what}: ${r.data}`);
    assert.ok(r.json && typeof r.json.error === 'string', `no JSON error: ${r.data}`);
    assert.equal(r.json.field, field, r.json.error);
    if (pattern) assert.match(r.json.error, pattern);
    return r.json;
  };

  test('fits the face to its own landmarks', async () => {
    const r = await postFit(server.port, canonicalLandmarks(), '?variant=canonical');
    assert.equal(r.status, 200, String(r.data));
    const a = r.json;
    assert.equal(a.format, 'adm-fit');
    assert.equal(a.variant, 'canonical');
    assert.equal(a.landmarks_used, 468);
    assert.ok(a.residuals.nme < 0.01, `NME ${a.residuals.nme}`);
    assert.ok(Math.abs(a.pose.yaw) < 2 && Math.abs(a.pose.pitch) < 2 && Math.abs(a.pose.roll) < 2, JSON.stringify(a.pose));
    assert.equal(a.fitted.length, 468);
    assert.ok(a.triangles.length > 800 && a.triangles.every((t) => t.length === 3 && t.every((i) => i >= 0 && i < 468)));
    // The parameters are the variant's, within the ranges GET /api/model gives (the sliders').
    const model = (await request(server.port, { path: '/api/model' })).json;
    assert.equal(model.can_fit, true);
    const variant = model.variants.find((v) => v.name === 'canonical');
    assert.equal(variant.can_fit, true);
    assert.deepEqual(Object.keys(a.parameters).sort(), variant.parameters.map((p) => p.name).sort());
    for (const p of variant.parameters) assert.ok(a.parameters[p.name] >= p.min && a.parameters[p.name] <= p.max, p.name);
    // The default variant is the first (hopper), and some groups can be held.
    const held = await postFit(server.port, canonicalLandmarks(), '?free=pose,camera');
    assert.equal(held.status, 200, String(held.data));
    assert.equal(held.json.variant, model.variants[0].name);
    for (const p of model.variants[0].parameters) assert.equal(held.json.parameters[p.name], p.default, p.name);
  });

  test('malformed bodies: 400 with the JSON path', async () => {
    const good = canonicalLandmarks();
    const edit = (f) => { const j = structuredClone(good); f(j); return j; };
    await expectError('{"format": "adm-landmarks"', 400, 'body', /^request: \$: not valid JSON/);
    await expectError('', 400, 'body', /\$/);
    await expectError('[1, 2, 3]', 400, 'body', /\$: expected an object/);
    await expectError(edit((j) => j.points.pop()), 400, 'body.points', /\$\.points: 467 entries/);
    await expectError(edit((j) => j.points.push([1, 2])), 400, 'body.points', /469 entries/);
    await expectError(edit((j) => { j.points[17][1] = 'NaN'; }), 400, 'body.points[17][1]', /\$\.points\[17\]\[1\]: expected a number/);
    await expectError(JSON.stringify(good).replace(/\[[-\d.e]+,/, '[NaN,'), 400, 'body', /not valid JSON/);
    await expectError(JSON.stringify(good).replace(/\[[-\d.e]+,/, '[1e999,'), 400, 'body', /not valid JSON/);
    await expectError(edit((j) => { j.points[3] = [1]; }), 400, 'body.points[3]', /\$\.points\[3\]/);
    await expectError(edit((j) => { j.scheme = 'dlib-68'; }), 400, 'body.scheme', /\$\.scheme: unknown scheme "dlib-68"/);
    await expectError(edit((j) => { j.format = 'adm-fit'; }), 400, 'body.format', /\$\.format/);
    await expectError(edit((j) => { j.version = 2; }), 400, 'body.version', /\$\.version/);
    await expectError(edit((j) => { j.units = 'mm'; }), 400, 'body.units', /\$\.units/);
    await expectError(edit((j) => { delete j.image; }), 400, 'body', /missing member "image"/);
    await expectError(edit((j) => { j.image.width = 10000; }), 400, 'body.image', /\$\.image/);
    await expectError(edit((j) => { j.points = j.points.map((p, i) => (i < 5 ? p : null)); }), 400, 'body.points', /5 landmarks/);
  });

  test('bad query parameters, a body over the limit, the wrong method', async () => {
    const good = canonicalLandmarks();
    await expectError(good, 400, 'variant', /unknown variant 'nobody'.*known: hopper/, '?variant=nobody');
    await expectError(good, 400, 'free', /unknown group 'colour'/, '?free=pose,colour');
    await expectError(good, 400, 'loss', /unknown query parameter/, '?loss=cauchy');
    await expectError(good, 400, 'free', /holding the pose/, '?free=expression');
    const big = JSON.stringify({ ...good, padding: 'x'.repeat(100 * 1024) });
    const r = await postFit(server.port, big);
    assert.equal(r.status, 413);
    assert.equal(r.json.field, 'body');
    assert.match(r.json.error, /65536/);
    const get = await request(server.port, { path: '/api/fit' });
    assert.equal(get.status, 405);
    assert.equal(get.headers.allow, 'POST');
    // Still serving.
    assert.equal((await postFit(server.port, good, '?variant=astronaut')).status, 200);
  });

  test('the photos and the detector files, with their types', async () => {
    const list = await request(server.port, { path: '/api/photos' });
    assert.equal(list.status, 200);
    assert.deepEqual(list.json.photos.map((p) => p.name), ['astronaut.png', 'grace_hopper.jpg']);
    const model = (await request(server.port, { path: '/api/model' })).json;
    assert.deepEqual(model.photos, list.json.photos);
    const jpg = await request(server.port, { path: '/api/photos/grace_hopper.jpg' });
    assert.equal(jpg.status, 200);
    assert.equal(jpg.headers['content-type'], 'image/jpeg');
    assert.deepEqual(jpg.data, fs.readFileSync(path.join(dataDir, 'face', 'photos', 'grace_hopper.jpg')));
    assert.equal((await request(server.port, { path: '/api/photos/astronaut.png' })).headers['content-type'], 'image/png');
    for (const bad of ['/api/photos/nobody.png', '/api/photos/..%2fNOTICE.md', '/api/photos/%2e%2e', '/api/photos/../face/NOTICE.md'])
      assert.equal((await request(server.port, { path: bad })).status, 404, bad);
    for (const [file, type] of [['tfjs/tfjs-backend-wasm-simd.wasm', 'application/wasm'],
                                ['tfjs/tfjs-backend-wasm.wasm', 'application/wasm'],
                                ['tfjs/tf-core.min.js', /^application\/javascript/],
                                ['detector/facemesh.js', /^application\/javascript/],
                                ['fit.js', /^application\/javascript/],
                                ['detector/models/facemesh.json', 'application/json'],
                                ['detector/models/facemesh.bin', 'application/octet-stream']]) {
      const f = await request(server.port, { path: `/${file}` });
      assert.equal(f.status, 200, file);
      if (typeof type === 'string') assert.equal(f.headers['content-type'], type, file);
      else assert.match(f.headers['content-type'], type, file);
    }
  });
});

test('a model that is not a face cannot be fitted (409)', async () => {
  const bumps = path.join(env('ADM_WEB_DIR'), '..', 'examples', 'models', 'bumps.json');
  const other = await startServer([bumps]);
  try {
    const r = await postFit(other.port, canonicalLandmarks());
    assert.equal(r.status, 409, String(r.data));
    assert.equal(r.json.field, 'variant');
    assert.match(r.json.error, /not a face model/);
    const model = (await request(other.port, { path: '/api/model' })).json;
    assert.equal(model.can_fit, false);
    assert.deepEqual(model.photos, []);
  } finally {
    await other.stop('SIGTERM');
  }
});

// ---- the page ------------------------------------------------------------------------------

// The page's formatValue (app.js), to check what the sliders show.
const formatValue = (x) => {
  if (x === 0) return '0';
  const a = Math.abs(x);
  return a >= 100 ? x.toFixed(0) : a >= 0.01 ? x.toFixed(3) : x.toExponential(1);
};

// Nothing in flight and the mesh shown made from the page's current parameters.
const settled = (page) => page.waitForFunction(() => {
  const v = window.admViewer;
  if (!v || !v.ready || v.inFlight || !v.lastStats || v.lastStats.variant !== v.variant) return false;
  return Object.entries(v.params).every(([k, x]) => v.lastStats.parameters[k] === x);
}, null, { timeout: 20000 });

// The overlay canvas: the share of pixels that are not black (the photo is drawn), and of those
// in the marks' colours (the detected green, the fitted blue, the residuals' orange, the
// wireframe's yellow), which a dimmed photo hardly has.
const overlayPixels = (page) => page.evaluate(() => {
  const c = document.getElementById('fit-canvas');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let drawn = 0, marks = 0;
  for (let i = 0; i < d.length; i += 4) {
    const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
    if (r + g + b > 30) ++drawn;
    const green = g > 180 && r < 120 && b < 120, blue = b > 180 && r < 100 && g < 190;
    const orange = r > 200 && g > 60 && g < 150 && b < 90, yellow = r > 180 && g > 160 && b < 90;
    if (green || blue || orange || yellow) ++marks;
  }
  const n = c.width * c.height;
  return { width: c.width, height: c.height, drawn: drawn / n, marks: marks / n };
});

async function fitPhoto(page, photo) {
  const before = await page.evaluate(() => window.admViewer.fit.count);
  await page.selectOption('#fit-photo', { label: photo });
  await page.click('#fit-run');
  await page.waitForFunction((n) => {
    const f = window.admViewer.fit;
    return !f.running && (f.count > n || f.lastError);
  }, before, { timeout: 40000 });
  const f = await page.evaluate(() => {
    const s = window.admViewer.fit;
    return { count: s.count, lastError: s.lastError, result: s.lastResult, applied: s.applied, detectMs: s.detectMs,
             roundTripMs: s.roundTripMs, loadSeconds: s.loadSeconds, backend: s.backend, simd: s.simd, faces: s.faces,
             landmarks: s.landmarks };
  });
  assert.equal(f.lastError, null, JSON.stringify(f.lastError));
  assert.equal(f.count, before + 1);
  return f;
}

async function checkSliders(page, result, variantName) {
  await settled(page);
  const st = await page.evaluate(() => ({ params: window.admViewer.params, stats: window.admViewer.lastStats,
                                          model: window.admViewer.model, variant: window.admViewer.variant }));
  assert.equal(st.variant, variantName);
  const variant = st.model.variants.find((v) => v.name === variantName);
  let moved = 0;
  for (const p of variant.parameters) {
    const fitted = result.parameters[p.name];
    assert.equal(st.params[p.name], fitted, `${p.name}: the page has ${st.params[p.name]}, the fit ${fitted}`);
    assert.equal(st.stats.parameters[p.name], fitted, `${p.name}: the mesh was adapted for another value`);
    const out = await page.textContent(`#params label:has(input[data-param="${p.name}"]) output`);
    assert.equal(out, formatValue(fitted), p.name);
    const position = Number(await page.inputValue(`#params input[data-param="${p.name}"]`));
    const expected = Math.round(1000 * (fitted - p.min) / (p.max - p.min));
    assert.ok(Math.abs(position - expected) <= 1, `${p.name}: slider at ${position}, expected ${expected}`);
    if (Math.abs(fitted - p.default) > 1e-3) ++moved;
  }
  assert.ok(moved >= 1, 'no slider moved');
  return moved;
}

test('the page detects the face in a portrait, fits it and moves the sliders', { timeout: 90000 }, async () => {
  const t0 = Date.now();
  const browser = await launchBrowser();
  const problems = [];
  try {
    const page = await browser.newPage({ viewport: { width: 1280, height: 760 } });
    page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
    page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
    const fetched = [];
    page.on('request', (r) => fetched.push(r.url()));
    await page.goto(server.url);
    await page.waitForFunction(() => window.admViewer && window.admViewer.ready, null, { timeout: 20000 });
    await settled(page);
    assert.equal(await page.evaluate(() => window.admViewer.variant), 'hopper');
    assert.equal(await page.isHidden('#photo'), true);
    const photos = await page.$$eval('#fit-photo option', (os) => os.map((o) => o.textContent));
    assert.deepEqual(photos.slice(0, 2), ['astronaut.png', 'grace_hopper.jpg']);

    // Grace Hopper's portrait on her own variant.
    const hopper = await fitPhoto(page, 'grace_hopper.jpg');
    assert.equal(hopper.backend, 'wasm');
    assert.equal(hopper.faces >= 1, true);
    const r = hopper.result;
    assert.equal(r.variant, 'hopper');
    assert.equal(r.landmarks_used, 468);
    assert.ok(r.residuals.nme < 0.04, `NME ${(100 * r.residuals.nme).toFixed(2)} %`);
    assert.ok(r.solver.converged, r.solver.termination);
    assert.ok(Math.abs(r.pose.yaw) < 45 && Math.abs(r.pose.roll) < 30, JSON.stringify(r.pose));
    assert.equal(hopper.landmarks.image.file, 'grace_hopper.jpg');
    assert.equal(hopper.landmarks.points.length, 468);
    assert.equal(await page.isVisible('#photo'), true);
    const moved = await checkSliders(page, r, 'hopper');
    assert.match(await page.textContent('#fit-stat-nme'), /^\d+\.\d\d %$/);
    assert.equal(await page.textContent('#fit-stat-rms'), `${r.residuals.rms.toFixed(2)} px`);
    assert.match(await page.textContent('#fit-stat-angles'), /° \/ .*° \/ .*°$/);
    const px = await overlayPixels(page);
    assert.ok(px.width > 0 && px.drawn > 0.5, `the photo covers ${(100 * px.drawn).toFixed(1)} % of the overlay`);
    assert.ok(px.marks > 0.003, `the marks cover ${(100 * px.marks).toFixed(2)} % of the overlay`);
    await page.screenshot({ path: path.join(outputDir(), 'fit-hopper.png') });
    console.log(`# grace_hopper.jpg on hopper: NME ${(100 * r.residuals.nme).toFixed(2)} %, RMS ${r.residuals.rms.toFixed(2)} px, ` +
                `yaw/pitch/roll ${r.pose.yaw.toFixed(1)}/${r.pose.pitch.toFixed(1)}/${r.pose.roll.toFixed(1)}; ` +
                `${moved} sliders moved; detector load ${hopper.loadSeconds.toFixed(2)} s (simd ${hopper.simd}), ` +
                `detection ${hopper.detectMs.toFixed(0)} ms, fit round trip ${hopper.roundTripMs.toFixed(0)} ms ` +
                `(solver ${(r.solver.seconds * 1e3).toFixed(0)} ms)`);

    // The astronaut on the PCA face: the identity sliders move too.
    await page.selectOption('#variant', 'pca');
    await settled(page);
    const astro = await fitPhoto(page, 'astronaut.png');
    assert.equal(astro.result.variant, 'pca');
    assert.ok(astro.result.residuals.nme < 0.04, `NME ${(100 * astro.result.residuals.nme).toFixed(2)} %`);
    await checkSliders(page, astro.result, 'pca');
    assert.ok(Math.abs(astro.result.parameters.pca_0) > 1e-3 || Math.abs(astro.result.parameters.pca_1) > 1e-3,
              'the identity was not fitted');
    assert.ok((await overlayPixels(page)).marks > 0.003);
    await page.screenshot({ path: path.join(outputDir(), 'fit-astronaut-pca.png') });
    console.log(`# astronaut.png on pca: NME ${(100 * astro.result.residuals.nme).toFixed(2)} %, pca_0 ` +
                `${astro.result.parameters.pca_0.toFixed(2)}, pca_1 ${astro.result.parameters.pca_1.toFixed(2)}; ` +
                `detection ${astro.detectMs.toFixed(0)} ms`);

    // A local file (the file chooser; a drop takes the same path): Hopper's portrait on the PCA face.
    const before = await page.evaluate(() => window.admViewer.fit.count);
    await page.setInputFiles('#fit-file', path.join(dataDir, 'face', 'photos', 'grace_hopper.jpg'));
    await page.waitForFunction((n) => !window.admViewer.fit.running && (window.admViewer.fit.count > n ||
                                                                        window.admViewer.fit.lastError), before,
                               { timeout: 40000 });
    const local = await page.evaluate(() => ({ photo: window.admViewer.fit.photo, error: window.admViewer.fit.lastError,
                                               result: window.admViewer.fit.lastResult }));
    assert.equal(local.error, null, JSON.stringify(local.error));
    assert.equal(local.photo, 'grace_hopper.jpg');
    assert.equal(local.result.variant, 'pca');
    assert.ok(local.result.residuals.nme < 0.04);
    await checkSliders(page, local.result, 'pca');

    // Everything came from adm serve.
    const origin = new URL(server.url).origin;
    const foreign = fetched.filter((u) => !u.startsWith(origin) && !u.startsWith('data:') && !u.startsWith('blob:'));
    assert.deepEqual(foreign, []);
    assert.ok(fetched.some((u) => u.endsWith('.wasm')), 'no wasm binary fetched');
    assert.deepEqual(problems, []);
    console.log(`# the page test took ${((Date.now() - t0) / 1000).toFixed(1)} s`);
  } finally {
    await browser.close();
  }
});
