// The viewer in a headless browser, as a user drives it: the page loads the model, draws the
// adapted mesh, re-adapts when a parameter slider is dragged (one request in flight at a
// time, the last setting wins), switches strategy, and shows the (u,v) domain.
import assert from 'node:assert/strict';
import path from 'node:path';
import { test } from 'node:test';

import { launchBrowser, openViewer, outputDir, startServer } from './support.mjs';

const state = (page) => page.evaluate(() => {
  const v = window.admViewer;
  return { ready: v.ready, requestCount: v.requestCount, responseCount: v.responseCount, inFlight: v.inFlight,
           lastStats: v.lastStats, lastError: v.lastError, meshVersion: v.meshVersion,
           positionsChecksum: v.positionsChecksum, strategy: v.strategy, params: v.params, renders: v.renders,
           lastRoundTripMs: v.lastRoundTripMs, maxInFlight: window.__maxInFlight };
});

// Settled: nothing in flight and the mesh shown was made from the page's current settings.
const settled = (page) => page.waitForFunction(() => {
  const v = window.admViewer;
  if (!v || !v.ready || v.inFlight || !v.lastStats) return false;
  const s = v.lastStats;
  return s.strategy === v.strategy && Object.entries(v.params).every(([k, x]) => s.parameters[k] === x);
}, null, { timeout: 20000 });

// The share of canvas pixels that are not the white background (after the next frame).
const drawnFraction = (page) => page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => {
  const c = document.querySelector('#view canvas');
  const copy = document.createElement('canvas');
  copy.width = c.width;
  copy.height = c.height;
  const g = copy.getContext('2d');
  g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, copy.width, copy.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) if (d[i] < 235 || d[i + 1] < 235 || d[i + 2] < 235) ++n;
  resolve(n / (copy.width * copy.height));
})));

// The canvas pixel showing the mean position of the mesh's boundary vertices whose (u,v) is in
// the box [u0, u1] x [v0, v1] (the rim of the mouth, or of an eye), after the next frame.
const rimPixel = (page, box) => page.evaluate((b) => new Promise((resolve) => requestAnimationFrame(() => {
  const v = window.admViewer, m = v.mesh, nf = m.stats.faces;
  const directed = new Set();
  for (let f = 0; f < nf; ++f)
    for (let c = 0; c < 3; ++c) directed.add(`${m.indices[3 * f + c]},${m.indices[3 * f + (c + 1) % 3]}`);
  const boundary = new Set();
  for (const e of directed) {
    const [a, b2] = e.split(',');
    if (!directed.has(`${b2},${a}`)) boundary.add(Number(a));
  }
  let n = 0, x = 0, y = 0, z = 0;
  for (const i of boundary) {
    const u = m.uv[2 * i], w = m.uv[2 * i + 1];
    if (u < b[0] || u > b[1] || w < b[2] || w > b[3]) continue;
    ++n;
    x += m.positions[3 * i]; y += m.positions[3 * i + 1]; z += m.positions[3 * i + 2];
  }
  const [px, py] = v.project(x / n, y / n, z / n);
  const c = document.querySelector('#view canvas');
  const copy = document.createElement('canvas');
  copy.width = c.width;
  copy.height = c.height;
  const g = copy.getContext('2d');
  g.drawImage(c, 0, 0);
  resolve({ rim: n, rgb: Array.from(g.getImageData(Math.round(px), Math.round(py), 1, 1).data.slice(0, 3)) });
})), box);

test('the viewer draws the model, re-adapts on a slider, switches strategy', { timeout: 60000 }, async () => {
  const server = await startServer();
  let browser;
  try {
    browser = await launchBrowser();
  } catch (e) {
    await server.stop('SIGTERM');  // or node waits for the child forever
    throw e;
  }
  try {
    // Every page error is a failure; never two POST /api/adapt in flight (window.__maxInFlight).
    const { page, problems } = await openViewer(browser, server.url, { readyTimeout: 20000 });
    await settled(page);
    const first = await state(page);
    assert.equal(first.lastError, null);
    assert.ok(first.meshVersion >= 1);
    assert.ok(first.lastStats.faces > 0 && first.lastStats.vertices > 0);
    assert.equal(first.strategy, 'contour');
    assert.equal(await page.textContent('#stat-faces'), first.lastStats.faces.toLocaleString('en'));
    assert.equal(await page.textContent('#stat-vertices'), first.lastStats.vertices.toLocaleString('en'));
    assert.match(await page.textContent('#stat-seconds'), /^\d+\.\d ms$/);
    const drawn = await drawnFraction(page);
    assert.ok(drawn > 0.05, `the mesh covers ${(100 * drawn).toFixed(2)}% of the canvas`);
    await page.screenshot({ path: path.join(outputDir(), 'viewer-initial.png') });

    // Drag the jaw's slider (the default model is the face) from its default to near its
    // right end.
    const slider = page.locator('#params input[type=range][data-param="jaw_open"]');
    const name = await slider.getAttribute('data-param');
    const box = await slider.boundingBox();
    const y = box.y + box.height / 2;
    const start = box.x + box.width * (Number(await slider.inputValue()) / Number(await slider.getAttribute('max')));
    await page.mouse.move(start, y);
    await page.mouse.down();
    const moves = 12;
    for (let i = 1; i <= moves; ++i) {
      await page.mouse.move(start + (box.x + box.width * 0.92 - start) * i / moves, y);
      await page.waitForTimeout(15);
    }
    await page.mouse.up();
    await settled(page);
    const moved = await state(page);
    assert.notEqual(moved.params[name], first.params[name], `slider ${name} did not move`);
    assert.equal(moved.lastStats.parameters[name], moved.params[name]);
    assert.ok(moved.meshVersion > first.meshVersion);
    assert.notEqual(moved.positionsChecksum, first.positionsChecksum, 'the mesh did not change');
    assert.ok(moved.requestCount > first.requestCount);
    assert.equal(moved.lastStats.incremental, true, 'a slider move re-adapts the existing mesh');
    assert.equal(moved.maxInFlight, 1, 'at most one request in flight');
    assert.equal(moved.responseCount, moved.requestCount);
    assert.equal(await page.textContent('#stat-faces'), moved.lastStats.faces.toLocaleString('en'));
    // The face reads as a face: through its open mouth a dark cavity, not the white page; its
    // eyes closed (the photo's eyes), not see-through.
    const mouth = await rimPixel(page, [0.40, 0.60, 0.303, 0.309]);
    assert.ok(mouth.rim > 10, `${mouth.rim} vertices on the mouth's rim`);
    assert.ok(Math.max(...mouth.rgb) < 90, `the open mouth shows ${mouth.rgb}`);
    for (const eye of [[0.27, 0.43, 0.59, 0.655], [0.57, 0.73, 0.59, 0.655]]) {
      const e = await rimPixel(page, eye);
      assert.ok(e.rim > 10, `${e.rim} vertices on an eye's rim`);
      assert.ok(Math.min(...e.rgb) < 235, `an eye shows ${e.rgb}: see-through`);
    }
    await page.screenshot({ path: path.join(outputDir(), 'viewer-jaw-open.png') });
    console.log(`# ${name}: ${first.params[name]} -> ${moved.params[name]}; ${moved.requestCount - first.requestCount} ` +
                `requests for ${moves} slider moves; ${moved.lastStats.faces} faces, round trip ` +
                `${moved.lastRoundTripMs.toFixed(1)} ms (server ${(moved.lastStats.server_seconds * 1e3).toFixed(1)} ms)`);

    // Another strategy: its thresholds replace the contour's, and the mesh is re-made.
    await page.selectOption('#strategy', 'normals');
    await settled(page);
    const normals = await state(page);
    assert.equal(normals.strategy, 'normals');
    assert.equal(normals.lastStats.strategy, 'normals');
    assert.ok('angle' in normals.lastStats.thresholds);
    assert.ok(await page.locator('#thresholds input[data-threshold=angle]').count() === 1);
    assert.notEqual(normals.positionsChecksum, moved.positionsChecksum);
    assert.equal(await page.textContent('#stat-faces'), normals.lastStats.faces.toLocaleString('en'));
    assert.ok((await drawnFraction(page)) > 0.05);
    await page.screenshot({ path: path.join(outputDir(), 'viewer-normals.png') });

    // The (u,v) view, with and without the wireframe: drawn either way.
    await page.check('#uvview');
    const uvDrawn = await drawnFraction(page);
    assert.ok(uvDrawn > 0.05, `the (u,v) view covers ${(100 * uvDrawn).toFixed(2)}%`);
    await page.screenshot({ path: path.join(outputDir(), 'viewer-uv.png') });
    await page.uncheck('#wireframe');
    assert.ok((await drawnFraction(page)) > 0.05);
    assert.deepEqual(problems, []);
  } finally {
    await browser.close();
    const { code, signal } = await server.stop('SIGINT');
    assert.equal(signal, null, `adm serve died of ${signal}: ${server.stderr()}`);
    assert.equal(code, 0, server.stderr());
  }
});
