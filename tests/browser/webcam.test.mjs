// The viewer's webcam mode and POST /api/track (docs/viewer.md, "Webcam").
//   - the API without a browser: a session's frames are tracked, the tracked expression is
//     applied to the variant shown (retargeting) and comes back with the mesh; malformed bodies,
//     a time that does not increase and bad landmarks are refused naming the field; concurrent
//     frames of one session are served one at a time (429) and nothing else breaks;
//   - the page in headless Chromium with a fake camera playing a video `adm animate` rendered
//     (--use-file-for-fake-video-capture): the detector in the page, the landmarks streamed,
//     the mesh and the sliders following the face; the tracked jaw follows the video's ground
//     truth; never more than one request in flight; the frames per second reported.
import assert from 'node:assert/strict';
import { spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';

import { canonicalLandmarks, chromium, decodeMesh, env, outputDir, postJson, request, startServer } from './support.mjs';

const dataDir = env('ADM_DATA_DIR');

const postTrack = (port, body) => postJson(port, '/api/track', body);

let server;
before(async () => { server = await startServer(); });
after(async () => {
  const { code, signal } = await server.stop('SIGINT');
  assert.equal(signal, null, `adm serve died of ${signal}: ${server.stderr()}`);
  assert.equal(code, 0, server.stderr());
});

describe('POST /api/track', () => {
  const expectError = async (body, status, field, pattern) => {
    const r = await postTrack(server.port, body);
    const what = typeof body === 'string' ? body.slice(0, 60) : JSON.stringify(body).slice(0, 80);
    assert.equal(r.status, status, `${what}: ${r.data}`);
    assert.ok(r.json && typeof r.json.error === 'string', `no JSON error: ${r.data}`);
    assert.equal(r.json.field, field, r.json.error);
    if (pattern) assert.match(r.json.error, pattern);
  };

  test('tracks a session and retargets the expression to the variant shown', async () => {
    const model = (await request(server.port, { path: '/api/model' })).json;
    assert.equal(typeof model.track_variant, 'string');
    const tracking = model.variants.find((v) => v.name === model.track_variant);
    assert.ok(tracking.parameters.some((p) => p.name.startsWith('pca_')), 'the tracker fits a face with an identity');
    const landmarks = canonicalLandmarks();
    let last = null;
    for (let i = 0; i < 6; ++i) {
      const r = await postTrack(server.port, { session: 'api-test', time: i / 30, landmarks, variant: 'hopper' });
      assert.equal(r.status, 200, String(r.data));
      const m = decodeMesh(r.data);
      assert.ok(m.nf > 100, `${m.nf} triangles`);
      const t = m.stats.track;
      assert.equal(t.session, 'api-test');
      assert.equal(t.frames, i + 1);
      assert.equal(t.tracked, true, t.status);
      assert.ok(t.residual_rms < 3, `residual ${t.residual_rms} px on the model's own landmarks`);
      last = m;
    }
    // Retargeting: hopper's parameters that the tracking model shares by name carry the
    // tracked values, and the mesh was adapted for exactly those.
    const t = last.stats.track;
    const hopper = model.variants.find((v) => v.name === 'hopper');
    const shared = hopper.parameters.filter((p) => p.name in t.parameters);
    assert.ok(shared.length >= 5, 'the muscles are shared');
    assert.ok(!('pca_0' in t.applied), 'hopper has no identity parameters to take');
    for (const p of shared) {
      const x = Math.min(p.max, Math.max(p.min, t.parameters[p.name]));
      assert.equal(t.applied[p.name], x, p.name);
      assert.equal(last.stats.parameters[p.name], x, `${p.name}: the mesh is not the tracked expression's`);
    }
    // The canonical face is neutral: the jaw is tracked closed, the head straight.
    assert.ok(Math.abs(t.parameters.jaw_open) < 0.15, `jaw_open ${t.parameters.jaw_open}`);
    assert.ok(Math.abs(t.pose.yaw) < 3 && Math.abs(t.pose.pitch) < 3 && Math.abs(t.pose.roll) < 3, JSON.stringify(t.pose));
    // No face in a frame: reported, the filter predicts, the mesh still comes.
    const lost = await postTrack(server.port, { session: 'api-test', time: 0.3, landmarks: null, variant: 'hopper' });
    assert.equal(lost.status, 200, String(lost.data));
    const lt = decodeMesh(lost.data).stats.track;
    assert.equal(lt.tracked, false);
    assert.match(lt.status, /lost/);
    // reset starts the session over at any time.
    const again = await postTrack(server.port, { session: 'api-test', time: 0, landmarks, reset: true });
    assert.equal(again.status, 200, String(again.data));
    assert.equal(decodeMesh(again.data).stats.track.frames, 1);
  });

  test('refuses malformed frames naming the field', async () => {
    const landmarks = canonicalLandmarks();
    await expectError('{"session": "a", "time": 0,', 400, 'body', /not valid JSON/);
    await expectError({ time: 0, landmarks }, 400, 'session', /missing/);
    await expectError({ session: 'a', landmarks }, 400, 'time', /missing/);
    await expectError({ session: 'a', time: 0 }, 400, 'landmarks', /missing/);
    await expectError({ session: 'a/b', time: 0, landmarks }, 400, 'session', /A-Z/);
    await expectError({ session: 'x'.repeat(65), time: 0, landmarks }, 400, 'session');
    await expectError({ session: 'a', time: 'soon', landmarks }, 400, 'time', /number/);
    await expectError({ session: 'a', time: 0, landmarks, reset: 1 }, 400, 'reset');
    await expectError({ session: 'a', time: 0, landmarks, colour: 'red' }, 400, 'colour', /unknown field/);
    await expectError({ session: 'a', time: 0, landmarks, variant: 'nobody' }, 400, 'variant', /unknown variant/);
    await expectError({ session: 'a', time: 0, landmarks, params: { jaw_open: 7 } }, 400, 'params.jaw_open', /outside/);
    const bad = canonicalLandmarks();
    bad.points[3] = ['x', 1];
    await expectError({ session: 'a', time: 0, landmarks: bad }, 400, 'landmarks.points[3][0]');
    await expectError({ session: 'a', time: 0, landmarks: { ...landmarks, scheme: 'dlib-68' } }, 400, 'landmarks.scheme');
    // Times must increase within a session.
    assert.equal((await postTrack(server.port, { session: 'timed', time: 1, landmarks })).status, 200);
    await expectError({ session: 'timed', time: 1, landmarks }, 400, 'time', /does not follow/);
    await expectError({ session: 'timed', time: 0.5, landmarks }, 400, 'time', /does not follow/);
    const get = await request(server.port, { path: '/api/track' });
    assert.equal(get.status, 405);
  });

  test('serves a session one frame at a time', async () => {
    const landmarks = canonicalLandmarks();
    // Eight frames of one session at once: each is served (200) or refused as busy (429,
    // naming the session); none fails otherwise.
    const answers = await Promise.all(Array.from({ length: 8 }, (_, i) =>
      postTrack(server.port, { session: 'burst', time: 1 + i / 30, landmarks, strategy: 'uniform' })));
    let served = 0;
    for (const r of answers) {
      if (r.status === 429) {
        assert.equal(r.json.field, 'session');
        continue;
      }
      if (r.status === 400) {  // served after a later time: refused as not increasing
        assert.equal(r.json.field, 'time', r.json.error);
        continue;
      }
      assert.equal(r.status, 200, String(r.data));
      ++served;
    }
    assert.ok(served >= 1);
  });
});

describe('adm serve --person', () => {
  test('adds a person adm fit --new-person made, whom tracking retargets to', async () => {
    const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'adm-person-'));
    try {
      const made = spawnSync(env('ADM_CLI'), ['fit', path.join(dataDir, 'face', 'photos', 'astronaut.png'),
                                              '--new-person', 'ada', '--out', dir], { encoding: 'utf8' });
      assert.equal(made.status, 0, made.stdout + made.stderr);
      const other = await startServer(['--person', path.join(dir, 'ada.json')]);
      try {
        const model = (await request(other.port, { path: '/api/model' })).json;
        const ada = model.variants.find((v) => v.name === 'ada');
        assert.ok(ada, JSON.stringify(model.variants.map((v) => v.name)));
        assert.equal(ada.can_fit, true);
        assert.equal(ada.has_texture, true);
        assert.equal((await request(other.port, { path: '/api/texture/ada' })).status, 200);
        const r = await postTrack(other.port, { session: 's', time: 0, landmarks: canonicalLandmarks(), variant: 'ada' });
        assert.equal(r.status, 200, String(r.data));
        const m = decodeMesh(r.data);
        assert.equal(m.stats.variant, 'ada');
        assert.ok('jaw_open' in m.stats.track.applied, 'the muscles retarget to the new person');
      } finally {
        await other.stop('SIGTERM');
      }
      // A model that is not a face is refused, naming the file.
      const bumps = path.join(dataDir, '..', 'examples', 'models', 'bumps.json');
      const bad = spawnSync(env('ADM_CLI'), ['serve', '--port', '0', '--person', bumps], { encoding: 'utf8', timeout: 60000 });
      assert.equal(bad.status, 2, bad.stdout + bad.stderr);
      assert.match(bad.stderr, /bumps\.json/);
    } finally {
      fs.rmSync(dir, { recursive: true, force: true });
    }
  });
});

// ---- the page, with a fake camera ------------------------------------------------------------

// 4 s: still and neutral, the jaw opening while the head turns a little, held, closing.
const kPath = {
  fps: 30, size: [320, 240], camera: { vertical_fov_degrees: 63 },
  keyframes: [
    { time: 0.0, parameters: { jaw_open: 0.0, smile_left: 0.0, smile_right: 0.0 },
      pose: { yaw: 0, pitch: 0, roll: 0, translation: [0, 0, -24] } },
    { time: 1.0, parameters: { jaw_open: 0.0 }, pose: { yaw: 0 } },
    { time: 1.8, parameters: { jaw_open: 0.9 }, pose: { yaw: 10 } },
    { time: 3.0, parameters: { jaw_open: 0.9 }, pose: { yaw: 10 } },
    { time: 3.8, parameters: { jaw_open: 0.0 }, pose: { yaw: 0 } },
    { time: 4.0, parameters: { jaw_open: 0.0 }, pose: { yaw: 0 } }],
};

describe('the webcam mode in headless Chromium', () => {
  let dir, video, truth, browser;
  before(() => {
    dir = fs.mkdtempSync(path.join(os.tmpdir(), 'adm-webcam-'));
    fs.writeFileSync(path.join(dir, 'path.json'), JSON.stringify(kPath));
    video = path.join(dir, 'face.y4m');
    const r = spawnSync(env('ADM_CLI'), ['animate', 'hopper', '--path', path.join(dir, 'path.json'), '--out', video,
                                         '--pixel-format', 'yuv420p', '--truth', path.join(dir, 'truth.json')],
                        { encoding: 'utf8' });
    assert.equal(r.status, 0, r.stdout + r.stderr);
    assert.match(fs.readFileSync(video).subarray(0, 64).toString('latin1'), /^YUV4MPEG2 .*C420/);
    truth = JSON.parse(fs.readFileSync(path.join(dir, 'truth.json'), 'utf8'));
  });
  after(async () => {
    if (browser) await browser.close();
    fs.rmSync(dir, { recursive: true, force: true });
  });

  test('tracks the face in the video, the mesh and the sliders following it', async () => {
    browser = await chromium().launch({
      executablePath: process.env.ADM_CHROMIUM || '/usr/bin/chromium',
      headless: true,
      args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
             '--use-fake-ui-for-media-stream', '--use-fake-device-for-media-stream',
             `--use-file-for-fake-video-capture=${video}`],
    });
    const page = await browser.newPage({ viewport: { width: 700, height: 450 } });
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(server.url);
    await page.waitForFunction(() => window.admViewer && window.admViewer.ready, null, { timeout: 30000 });
    const versionBefore = await page.evaluate(() => window.admViewer.meshVersion);
    await page.click('#cam-run');
    // Two loops of the 4 s video, or 60 s at most (the detector runs on one wasm thread).
    const deadline = Date.now() + 60000;
    let s;
    for (;;) {
      await page.waitForTimeout(500);
      s = await page.evaluate(() => {
        const w = window.admViewer.webcam;
        return { running: w.running, answered: w.answered, tracked: w.tracked, frames: w.frames, fps: w.fps,
                 dropped: w.dropped, presented: w.presented, maxInFlight: w.maxInFlight, lastError: w.lastError,
                 detectMs: w.detectMs, roundTripMs: w.roundTripMs, size: w.size, history: w.history,
                 stageMs: w.stageMs };
      });
      assert.ok(s.running || s.lastError === null, `the webcam stopped: ${JSON.stringify(s.lastError)}`);
      const span = s.history.length > 1 ? s.history[s.history.length - 1].time - s.history[0].time : 0;
      if ((span >= 8.5 && s.answered >= 40) || Date.now() > deadline) break;
    }
    assert.deepEqual(errors, []);
    assert.equal(s.lastError, null, JSON.stringify(s.lastError));
    assert.ok(s.answered >= 30, `${s.answered} frames answered in 60 s`);
    assert.ok(s.maxInFlight <= 1, `${s.maxInFlight} requests in flight at once`);
    // Frames are read only when new, and at most one more than the camera presented (the
    // counter starts with the first callback); the rest were dropped, never queued.
    assert.ok(s.frames <= s.presented + 1, `${s.frames} frames read, ${s.presented} presented`);
    assert.ok(s.dropped >= 0 && s.dropped <= s.presented);
    assert.ok(s.tracked >= 0.9 * s.answered, `${s.tracked} of ${s.answered} frames tracked`);
    assert.deepEqual(s.size, [320, 240]);
    const st = await page.evaluate(() => ({ version: window.admViewer.meshVersion, stats: window.admViewer.lastStats,
                                            params: window.admViewer.params }));
    assert.ok(st.version >= versionBefore + s.answered, 'a mesh drawn per answered frame');
    // The sliders and the mesh hold the tracked expression.
    for (const [name, x] of Object.entries(st.stats.track.applied)) {
      assert.equal(st.params[name], x, name);
      assert.equal(st.stats.parameters[name], x, name);
    }

    // The tracked jaw against the truth. The fake camera loops the file from when the page
    // opened it, at an offset this test does not know: the best offset over one loop, then
    // the correlation and the RMS error there.
    const period = truth.frames.length / kPath.fps;
    const truthAt = (t) => {
      const i = Math.floor(((t % period) + period) % period * kPath.fps);
      return truth.frames[Math.min(i, truth.frames.length - 1)].parameters.jaw_open;
    };
    const samples = s.history.filter((h) => h.tracked);
    const t0 = samples[0].time;
    const tracked = samples.map((h) => h.parameters.jaw_open);
    let best = { corr: -2, offset: 0, rms: Infinity };
    for (let k = 0; k < truth.frames.length; ++k) {
      const offset = k / kPath.fps;
      const want = samples.map((h) => truthAt(h.time - t0 + offset));
      const mean = (a) => a.reduce((x, y) => x + y, 0) / a.length;
      const ma = mean(tracked), mb = mean(want);
      let sab = 0, saa = 0, sbb = 0, se = 0;
      for (let i = 0; i < want.length; ++i) {
        sab += (tracked[i] - ma) * (want[i] - mb);
        saa += (tracked[i] - ma) ** 2;
        sbb += (want[i] - mb) ** 2;
        se += (tracked[i] - want[i]) ** 2;
      }
      const corr = saa > 0 && sbb > 0 ? sab / Math.sqrt(saa * sbb) : -1;
      if (corr > best.corr) best = { corr, offset, rms: Math.sqrt(se / want.length) };
    }
    const range = Math.max(...tracked) - Math.min(...tracked);
    const report = { answered: s.answered, tracked: s.tracked, fps: s.fps, presented: s.presented, dropped: s.dropped,
                     detect_ms: s.detectMs, round_trip_ms: s.roundTripMs, jaw_correlation: best.corr,
                     jaw_rms: best.rms, jaw_range: range, offset_s: best.offset,
                     ms_per_frame: Object.fromEntries(Object.entries(s.stageMs).map(([k, v]) => [k, v / s.frames])) };
    fs.writeFileSync(path.join(outputDir(), 'webcam.json'), JSON.stringify(report, null, 2));
    console.log(`webcam mode: ${JSON.stringify(report)}`);
    assert.ok(range > 0.45, `the tracked jaw spans ${range} (the truth 0 .. 0.9)`);
    assert.ok(best.corr > 0.8, `the tracked jaw correlates ${best.corr} with the truth`);
    assert.ok(best.rms < 0.25, `the tracked jaw is ${best.rms} RMS from the truth`);
    await page.screenshot({ path: path.join(outputDir(), 'webcam.png') });
    await page.click('#cam-run');  // stop
    await page.waitForFunction(() => !window.admViewer.webcam.running);
  });
});
