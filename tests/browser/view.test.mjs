// View-dependent adaptation in the viewer (docs/viewer.md, "The camera"): the page sends its
// orbit camera with each request; with the "view" strategy, zooming onto an eye refines the
// mesh there and zooming back out simplifies it again, one state re-adapted incrementally;
// the budget slider holds the face count wherever the camera looks.
import assert from 'node:assert/strict';
import path from 'node:path';
import { test } from 'node:test';

import { launchBrowser, openViewer, outputDir, startServer } from './support.mjs';

// The face's left eye (the subject's right) in (u,v): the box of its rim (viewer.test.mjs).
const kEyeBox = [0.27, 0.43, 0.59, 0.655];

// Nothing in flight (the page sends the latest settings and camera before clearing inFlight)
// and the mesh shown is the current strategy's.
const settled = (page) => page.waitForFunction(() => {
  const v = window.admViewer;
  return v && v.ready && !v.inFlight && v.lastStats && v.lastStats.strategy === v.strategy;
}, null, { timeout: 60000 });

// The eye: the mean (u,v) and 3D position of the mesh's boundary vertices in the rim's box.
const findEye = (page) => page.evaluate((b) => {
  const m = window.admViewer.mesh, nf = m.stats.faces;
  const directed = new Set();
  for (let f = 0; f < nf; ++f)
    for (let c = 0; c < 3; ++c) directed.add(`${m.indices[3 * f + c]},${m.indices[3 * f + (c + 1) % 3]}`);
  const uv = [0, 0], p = [0, 0, 0];
  let n = 0;
  for (const e of directed) {
    const [a, b2] = e.split(',');
    if (directed.has(`${b2},${a}`)) continue;
    const i = Number(a), u = m.uv[2 * i], w = m.uv[2 * i + 1];
    if (u < b[0] || u > b[1] || w < b[2] || w > b[3]) continue;
    ++n;
    uv[0] += u; uv[1] += w;
    for (let k = 0; k < 3; ++k) p[k] += m.positions[3 * i + k];
  }
  return { n, uv: uv.map((x) => x / n), position: p.map((x) => x / n) };
}, kEyeBox);

// The mesh's own faces (not the eyes' and mouth's closing triangles) whose centroid's (u,v) is
// within r of uv, and all of them.
const facesNear = (page, uv, r) => page.evaluate(([c, radius]) => {
  const v = window.admViewer, m = v.mesh, nf = m.stats.faces;
  let near = 0;
  for (let f = 0; f < nf; ++f) {
    let u = 0, w = 0;
    for (let k = 0; k < 3; ++k) {
      u += m.uv[2 * m.indices[3 * f + k]] / 3;
      w += m.uv[2 * m.indices[3 * f + k] + 1] / 3;
    }
    if (Math.hypot(u - c[0], w - c[1]) < radius) ++near;
  }
  return { near, faces: nf, stats: v.lastStats, requests: v.requestCount };
}, [uv, r]);

// After an action that sends requests: settled, with more requests sent than `before`.
async function settledAfter(page, before) {
  await page.waitForFunction((n) => window.admViewer.requestCount > n, before, { timeout: 10000 });
  await settled(page);
}
const requests = (page) => page.evaluate(() => window.admViewer.requestCount);

// Scroll the wheel over the canvas (negative: zoom in), as a user would, a few notches.
async function wheel(page, deltaY, notches) {
  const box = await page.locator('#view canvas').boundingBox();
  await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  for (let i = 0; i < notches; ++i) {
    await page.mouse.wheel(0, deltaY);
    await page.waitForTimeout(40);
  }
}

test('zooming onto an eye refines it, zooming out simplifies it; the budget holds', { timeout: 170000 }, async () => {
  const server = await startServer();
  let browser;
  try {
    browser = await launchBrowser();
  } catch (e) {
    await server.stop('SIGTERM');
    throw e;
  }
  try {
    // Every page error is a failure; never two POST /api/adapt in flight (window.__maxInFlight).
    const { page, problems } = await openViewer(browser, server.url, { readyTimeout: 30000 });
    await settled(page);
    const eye = await findEye(page);
    assert.ok(eye.n > 10, `${eye.n} vertices on the eye's rim`);

    // The view-dependent strategy, from the framed camera.
    let before = await requests(page);
    await page.selectOption('#strategy', 'view');
    await settledAfter(page, before);
    assert.equal(await page.locator('#thresholds input[data-threshold=pixels]').count(), 1);
    // The request carried the framed camera, in the server's convention: projected with it, the
    // eye lands on the pixel where the page draws it.
    const check = await page.evaluate((p) => {
      const v = window.admViewer, { pose, camera } = v.lastCamera, R = pose.rotation, t = pose.translation;
      const X = [0, 1, 2].map((i) => R[i][0] * p[0] + R[i][1] * p[1] + R[i][2] * p[2] + t[i]);
      const px = [camera.cx + camera.focal * X[0] / -X[2], camera.cy - camera.focal * X[1] / -X[2]];
      const c = document.querySelector('#view canvas');
      const drawn = v.project(...p).map((x) => x * c.clientWidth / c.width);
      return { px, drawn, camera };
    }, eye.position);
    assert.ok(Math.hypot(check.px[0] - check.drawn[0], check.px[1] - check.drawn[1]) < 1,
              `the camera sent projects the eye to ${check.px}, the page draws it at ${check.drawn}`);

    const framed = await page.evaluate(() => window.admViewer.getOrbit());
    // Double-click the eye: the orbit turns about it, from where the camera is.
    before = await requests(page);
    const box = await page.locator('#view canvas').boundingBox();
    await page.mouse.dblclick(box.x + check.drawn[0], box.y + check.drawn[1]);
    await settledAfter(page, before);
    const aimed = await page.evaluate(() => window.admViewer.getOrbit());
    const miss = Math.hypot(...aimed.target.map((x, k) => x - eye.position[k]));
    assert.ok(miss < 1, `the orbit's target ${aimed.target} is ${miss} from the eye ${eye.position}`);
    const r = 0.05;
    const far = await facesNear(page, eye.uv, r);
    assert.equal(far.stats.strategy, 'view');
    assert.equal(far.stats.incremental, true, 'the camera is not part of the setting');
    await page.screenshot({ path: path.join(outputDir(), 'view-far.png') });

    // Zoom in with the wheel, to a few cm from the eye.
    before = await requests(page);
    await wheel(page, -400, 5);  // the radius times e^-2
    await settledAfter(page, before);
    const zoomed = await page.evaluate(() => window.admViewer.getOrbit());
    assert.ok(zoomed.radius < framed.radius / 5, `zoomed to ${zoomed.radius} from ${framed.radius}`);
    const near = await facesNear(page, eye.uv, r);
    assert.ok(near.requests > far.requests, 'zooming sent requests');
    assert.equal(near.stats.incremental, true);
    assert.ok(near.near > 2 * far.near, `faces near the eye: ${far.near} from afar, ${near.near} zoomed in`);
    await page.screenshot({ path: path.join(outputDir(), 'view-eye.png') });

    // Back out: the eye's detail goes again.
    before = await requests(page);
    await wheel(page, 400, 5);
    await settledAfter(page, before);
    const out = await facesNear(page, eye.uv, r);
    assert.ok(out.near < near.near / 2, `faces near the eye: ${near.near} zoomed in, ${out.near} zoomed out`);
    assert.ok(out.near < 1.5 * far.near + 10, `${out.near} zoomed out again, ${far.near} before`);

    // Drag the face around to see it from behind: its faces face away, so they go back toward
    // the base (not all the way: a weld needs its coarser faces back-facing too, by a margin
    // that grows with how much the surface turns inside them — view_criterion.h — and the face
    // is curved); dragged back, the detail returns.
    const drag = async (dx) => {
      const c = await page.locator('#view canvas').boundingBox();
      const x0 = c.x + c.width / 2 - dx / 2, y0 = c.y + c.height / 2;
      await page.mouse.move(x0, y0);
      await page.mouse.down();
      for (let i = 1; i <= 10; ++i) {
        await page.mouse.move(x0 + dx * i / 10, y0);
        await page.waitForTimeout(30);
      }
      await page.mouse.up();
    };
    before = await requests(page);
    await drag(-314);  // the azimuth turned by about pi
    await settledAfter(page, before);
    const behind = await facesNear(page, eye.uv, r);
    assert.ok(behind.stats.view.moved);
    await page.screenshot({ path: path.join(outputDir(), 'view-behind.png') });
    assert.ok(behind.faces < 0.7 * out.faces, `${behind.faces} faces seen from behind (the base has ${behind.stats.base_faces}), ${out.faces} from the front`);
    before = await requests(page);
    await drag(314);
    await settledAfter(page, before);
    const front = await facesNear(page, eye.uv, r);
    assert.ok(front.faces > 1.3 * behind.faces, `${front.faces} faces from the front again, ${behind.faces} behind`);

    // The budget slider: off by default; moved, the mesh holds N - 1 or N faces (N ± 2 asked),
    // zoomed in and out.
    assert.equal(await page.textContent('#budget-value'), 'off');
    const slider = page.locator('#budget-slider');
    before = await requests(page);
    await slider.evaluate((el) => { el.value = String(Math.round(0.45 * Number(el.max))); el.dispatchEvent(new Event('input')); });
    const budget = await page.evaluate(() => window.admViewer.budget);
    assert.ok(budget > 500 && budget < 200000, `budget ${budget}`);
    await settledAfter(page, before);
    assert.equal(await page.textContent('#budget-value'), budget.toLocaleString('en'));
    const held = await facesNear(page, eye.uv, r);
    assert.ok(Math.abs(held.faces - budget) <= 2, `${held.faces} faces for a budget of ${budget}`);
    assert.equal(held.stats.budget, budget);
    before = await requests(page);
    await wheel(page, -400, 5);
    await settledAfter(page, before);
    const heldNear = await facesNear(page, eye.uv, r);
    assert.ok(Math.abs(heldNear.faces - budget) <= 2, `${heldNear.faces} faces zoomed in, budget ${budget}`);
    assert.ok(heldNear.near > held.near, `at a budget the detail moves to the eye: ${held.near} -> ${heldNear.near}`);
    before = await requests(page);
    await slider.evaluate((el) => { el.value = '0'; el.dispatchEvent(new Event('input')); });
    await settledAfter(page, before);
    assert.equal(await page.textContent('#budget-value'), 'off');
    assert.equal((await facesNear(page, eye.uv, r)).stats.budget, 0);

    const last = await page.evaluate(() => {
      const v = window.admViewer;
      return { max: window.__maxInFlight, v: { responseCount: v.responseCount, requestCount: v.requestCount,
                                               lastError: v.lastError } };
    });
    assert.equal(last.max, 1, 'at most one request in flight');
    assert.equal(last.v.responseCount, last.v.requestCount);
    assert.equal(last.v.lastError, null);
    console.log(`# faces within ${r} (u,v) of the eye: ${far.near} framed (${far.faces} in all), ${near.near} zoomed ` +
                `in (${near.faces}), ${out.near} zoomed out (${out.faces}); budget ${budget}: ${held.near} -> ` +
                `${heldNear.near} near the eye; ${behind.faces} faces from behind, ${front.faces} from the front again; ${last.v.requestCount} requests; the last zooming in: adapted in ` +
                `${(near.stats.seconds * 1e3).toFixed(1)} ms (set_view ${(near.stats.view.seconds * 1e3).toFixed(1)} ms, ` +
                `${near.stats.view.splits} splits, ${near.stats.view.welds} welds), server ` +
                `${(near.stats.server_seconds * 1e3).toFixed(1)} ms`);
    assert.deepEqual(problems, []);
  } finally {
    await browser.close();
    const { code, signal } = await server.stop('SIGINT');
    assert.equal(signal, null, `adm serve died of ${signal}: ${server.stderr()}`);
    assert.equal(code, 0, server.stderr());
  }
});
