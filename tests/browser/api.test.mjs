// adm serve's HTTP API as a hostile or careless client sees it: malformed and out-of-range
// requests get a 4xx with a JSON error naming the field, no path reaches a file outside the
// web root, concurrent requests each get their own answer, and the server keeps serving.
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';

import { decodeMesh, env, postAdapt, request, startServer } from './support.mjs';

const texture = path.join(env('ADM_DATA_DIR'), 'face', 'texture_astronaut.png');
const kMaxFaces = 40000;
let server, root, outside;

// A web root of our own: a page, a sub-folder, and symlinks pointing out of it.
before(async () => {
  const base = fs.mkdtempSync(path.join(os.tmpdir(), 'adm-serve-test-'));
  root = path.join(base, 'web');
  outside = path.join(base, 'secret.txt');
  fs.mkdirSync(path.join(root, 'sub'), { recursive: true });
  fs.writeFileSync(path.join(root, 'index.html'), '<!doctype html><title>root</title>');
  fs.writeFileSync(path.join(root, 'sub', 'page.js'), 'export const x = 1;');
  fs.writeFileSync(path.join(root, '.hidden'), 'dot file');
  fs.writeFileSync(outside, 'SECRET');
  fs.symlinkSync(outside, path.join(root, 'leak.txt'));
  fs.symlinkSync(base, path.join(root, 'up'));
  fs.symlinkSync(path.join(root, 'sub', 'page.js'), path.join(root, 'inside.js'));  // stays inside: served
  // The example model explicitly (the default is the face): its parameters are named below.
  const bumps = path.join(env('ADM_WEB_DIR'), '..', 'examples', 'models', 'bumps.json');
  server = await startServer([bumps, '--web-root', root, '--max-faces', String(kMaxFaces), '--max-level', '20',
                              '--texture', texture]);
});

after(async () => {
  const { code, signal } = await server.stop('SIGTERM');
  assert.equal(signal, null, server.stderr());
  assert.equal(code, 0, server.stderr());
  assert.match(server.stderr(), /stopped \(SIGTERM\)/);
  fs.rmSync(path.dirname(root), { recursive: true, force: true });
});

const expectError = async (body, status, field, pattern) => {
  const r = await postAdapt(server.port, body);
  assert.equal(r.status, status, `${typeof body === 'string' ? body.slice(0, 80) : JSON.stringify(body)}: ${r.data}`);
  assert.ok(r.json && typeof r.json.error === 'string', `no JSON error: ${r.data}`);
  assert.equal(r.json.field, field, r.json.error);
  if (pattern) assert.match(r.json.error, pattern);
  return r.json;
};

describe('GET /api/model', () => {
  test('describes variants, parameters, strategies and caps', async () => {
    const r = await request(server.port, { path: '/api/model' });
    assert.equal(r.status, 200);
    const m = r.json;
    assert.equal(m.variants.length, 1);
    assert.equal(m.variants[0].name, 'bumps');
    assert.equal(m.variants[0].has_texture, true);
    assert.deepEqual(m.parameters.map((p) => p.name), ['bump', 'ridge', 'dent']);
    for (const p of m.parameters) assert.ok(p.min <= p.default && p.default <= p.max);
    assert.deepEqual(m.strategies.map((s) => s.name).sort(), ['contour', 'contour+view', 'normals', 'uniform', 'view']);
    for (const s of m.strategies) assert.equal(s.needs_camera, s.name.endsWith('view'), s.name);
    for (const s of m.strategies)
      for (const t of s.thresholds) assert.ok(t.min <= t.default && t.default <= t.max, `${s.name}.${t.name}`);
    assert.deepEqual(m.caps, { max_faces: kMaxFaces, max_level: 20, max_body_bytes: 65536 });
  });
});

describe('POST /api/adapt', () => {
  test('answers a mesh in the documented format', async () => {
    const r = await postAdapt(server.port, { strategy: 'uniform', thresholds: { depth: 3 }, params: { bump: 1 } });
    assert.equal(r.status, 200, String(r.data));
    assert.equal(r.headers['content-type'], 'application/octet-stream');
    const m = decodeMesh(r.data);
    assert.equal(m.version, 2);
    assert.equal(m.stats.faces, m.nf);
    assert.equal(m.stats.vertices, m.nv);
    assert.ok(m.colors.every((c) => c === 1), 'not a face: no tint');
    assert.equal(m.stats.parameters.bump, 1);
    assert.ok(m.indices.every((i) => i < m.nv));
    for (let k = 0; k < m.nv; ++k) {
      const n = Math.hypot(m.normals[3 * k], m.normals[3 * k + 1], m.normals[3 * k + 2]);
      assert.ok(Math.abs(n - 1) < 1e-5, `normal ${k} has length ${n}`);
      assert.ok(m.uv[2 * k] >= 0 && m.uv[2 * k] <= 1 && m.uv[2 * k + 1] >= 0 && m.uv[2 * k + 1] <= 1);
    }
    // Uniform refinement: one more level doubles the faces [GVV §5.2.1].
    const deeper = decodeMesh((await postAdapt(server.port, { strategy: 'uniform', thresholds: { depth: 4 } })).data);
    assert.equal(deeper.nf, 2 * m.nf);
    // A face budget stops refinement before it is exceeded.
    const capped = decodeMesh((await postAdapt(server.port, { thresholds: { avg_error: 1e-5 }, max_faces: 700 })).data);
    assert.ok(capped.nf <= 700, `${capped.nf} faces`);
    assert.equal(capped.stats.stop, 'max_faces');
  });

  test('malformed bodies', async () => {
    await expectError('{"params": {"bump": 0.5}', 400, 'body', /not valid JSON/);
    await expectError('', 400, 'body');
    await expectError('[1, 2]', 400, 'body', /object/);
    await expectError('"contour"', 400, 'body');
    await expectError({ strategy: 'contour', colour: 'red' }, 400, 'colour', /unknown field/);
    await expectError({ params: [0.5] }, 400, 'params');
    await expectError({ thresholds: 3 }, 400, 'thresholds');
    await expectError({ variant: 7 }, 400, 'variant');
  });

  test('unknown names', async () => {
    await expectError({ variant: 'hopper' }, 400, 'variant', /known: bumps/);
    await expectError({ params: { jaw: 0.2 } }, 400, 'params.jaw', /known: bump, ridge, dent/);
    await expectError({ strategy: 'curvature' }, 400, 'strategy', /contour/);
    await expectError({ strategy: 'contour', thresholds: { angle: 10 } }, 400, 'thresholds.angle');
    await expectError({ strategy: 'uniform', thresholds: { avg_error: 0.1 } }, 400, 'thresholds.avg_error');
  });

  test('values out of range, non-finite, of the wrong kind', async () => {
    await expectError({ params: { bump: 1.5 } }, 400, 'params.bump', /outside \[0, 1\]/);
    await expectError({ params: { ridge: -2 } }, 400, 'params.ridge');
    await expectError({ params: { bump: '0.5' } }, 400, 'params.bump', /number/);
    await expectError({ params: { bump: null } }, 400, 'params.bump');
    await expectError('{"params": {"bump": 1e999}}', 400, 'body', /overflow/);
    await expectError('{"params": {"bump": NaN}}', 400, 'body');
    await expectError({ thresholds: { avg_error: -1e-3 } }, 400, 'thresholds.avg_error');
    await expectError({ thresholds: { avg_error: 0, max_error: 0 } }, 400, 'thresholds', /avg_error or max_error/);
    await expectError({ strategy: 'uniform', thresholds: { depth: 2.5 } }, 400, 'thresholds.depth', /integer/);
    await expectError({ strategy: 'normals', thresholds: { angle: 0 } }, 400, 'thresholds.angle');
    await expectError({ max_faces: 0 }, 400, 'max_faces');
    await expectError({ max_faces: kMaxFaces + 1 }, 400, 'max_faces');
    await expectError({ max_level: 21 }, 400, 'max_level');
    await expectError({ max_level: -1 }, 400, 'max_level');
  });

  test('the camera and the budget', async () => {
    // The unit square seen from above, 2 units away: fit.json's pose and camera.
    const pose = { rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], translation: [-0.5, -0.5, -2] };
    const camera = { focal: 400, cx: 160, cy: 120, width: 320, height: 240 };
    const view = { strategy: 'view', pose, camera };
    const ok = await postAdapt(server.port, view);
    assert.equal(ok.status, 200, String(ok.data));
    const far = decodeMesh(ok.data);
    assert.equal(far.stats.strategy, 'view');
    assert.equal(typeof far.stats.view.moved, 'boolean');
    // Closer: more faces, the same state re-adapted.
    const close = decodeMesh((await postAdapt(server.port, { ...view, pose: { ...pose, translation: [-0.5, -0.5, -0.5] } })).data);
    assert.equal(close.stats.incremental, true);
    assert.equal(close.stats.view.moved, true);
    assert.ok(close.nf > far.nf, `${far.nf} faces from 2 units, ${close.nf} from 0.5`);
    await expectError({ strategy: 'view' }, 400, 'camera', /needs the camera/);
    await expectError({ strategy: 'view', pose }, 400, 'camera');
    await expectError({ strategy: 'view', camera }, 400, 'pose');
    await expectError({ ...view, pose: { ...pose, rotation: [[1, 0, 0], [0, 1, 0], [0, 0, -1]] } }, 400, 'pose.rotation',
                      /not a rotation/);
    await expectError({ ...view, pose: { ...pose, translation: [0, 0, 'far'] } }, 400, 'pose.translation[2]');
    await expectError({ ...view, camera: { ...camera, width: 0 } }, 400, 'camera.width', /outside \[1, 8192\]/);
    await expectError({ ...view, camera: { ...camera, height: 10000 } }, 400, 'camera.height');
    await expectError({ ...view, camera: { ...camera, focal: -1 } }, 400, 'camera.focal');
    await expectError({ ...view, camera: { ...camera, zoom: 2 } }, 400, 'camera.zoom', /unknown member/);
    await expectError('{"strategy": "view", "pose": {"rotation": [[1,0,0],[0,1,0],[0,0,1]], "translation": [0,0,NaN]}, ' +
                      '"camera": {"focal": 400, "cx": 160, "cy": 120, "width": 320, "height": 240}}', 400, 'body');
    // The budget, for any strategy: N - 1 or N faces.
    for (const budget of [400, 2500]) {
      const m = decodeMesh((await postAdapt(server.port, { budget })).data);
      assert.ok(Math.abs(m.nf - budget) <= 2, `${m.nf} faces for a budget of ${budget}`);
      assert.equal(m.stats.budget, budget);
    }
    await expectError({ budget: 2.5 }, 400, 'budget', /integer/);
    await expectError({ budget: kMaxFaces + 1 }, 400, 'budget');
    await expectError({ budget: 3 }, 400, 'budget', /base/);
  });

  test('bodies over the size limit get 413', async () => {
    const big = JSON.stringify({ params: { bump: 0.5 }, padding: 'x'.repeat(100 * 1024) });
    const r = await postAdapt(server.port, big);
    assert.equal(r.status, 413);
    assert.equal(r.json.field, 'body');
    assert.match(r.json.error, /65536/);
    // Without a Content-Length (chunked) too.
    const chunked = await postAdapt(server.port, big, { chunked: true });
    assert.equal(chunked.status, 413);
    assert.equal(chunked.json.field, 'body');
    // A small chunked body is fine.
    assert.equal((await postAdapt(server.port, { params: { bump: 0.5 } }, { chunked: true })).status, 200);
  });

  test('concurrent requests each get their own answer', async () => {
    const bodies = [];
    for (let i = 0; i < 8; ++i) bodies.push({ params: { bump: i / 8, ridge: -0.5 + i / 10 } });  // one state
    for (const strategy of ['normals', 'uniform'])
      for (let i = 0; i < 3; ++i) bodies.push({ strategy, params: { dent: i / 3 } });  // two others
    const answers = await Promise.all(bodies.map((b) => postAdapt(server.port, b)));
    answers.forEach((r, i) => {
      assert.equal(r.status, 200, String(r.data));
      const m = decodeMesh(r.data);
      const want = bodies[i];
      assert.equal(m.stats.strategy, want.strategy || 'contour');
      for (const [k, x] of Object.entries(want.params)) assert.equal(m.stats.parameters[k], x);
      assert.ok(m.nf > 0 && m.indices.every((j) => j < m.nv));
    });
  });
});

describe('other routes', () => {
  test('the texture, and JSON 404/405 elsewhere under /api', async () => {
    const t = await request(server.port, { path: '/api/texture/bumps' });
    assert.equal(t.status, 200);
    assert.equal(t.headers['content-type'], 'image/png');
    assert.deepEqual([...t.data.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
    assert.deepEqual(t.data, fs.readFileSync(texture));
    const none = await request(server.port, { path: '/api/texture/nobody' });
    assert.equal(none.status, 404);
    assert.equal(none.json.field, 'variant');
    assert.equal((await request(server.port, { path: '/api/nothing' })).status, 404);
    const get = await request(server.port, { path: '/api/adapt' });
    assert.equal(get.status, 405);
    assert.equal(get.headers.allow, 'POST');
    const del = await request(server.port, { method: 'DELETE', path: '/api/adapt' });
    assert.ok(del.status >= 400 && del.status < 500, `DELETE: ${del.status}`);
  });

  test('static files inside the web root only', async () => {
    const index = await request(server.port, { path: '/' });
    assert.equal(index.status, 200);
    assert.match(index.headers['content-type'], /^text\/html/);
    assert.match(index.data.toString(), /<title>root<\/title>/);
    assert.equal((await request(server.port, { path: '/sub/page.js' })).status, 200);
    const js = await request(server.port, { path: '/sub/page.js', headers: { 'Accept-Encoding': 'gzip, deflate, br' } });
    assert.match(js.headers['content-type'], /^application\/javascript/);
    assert.equal(js.headers['content-encoding'], undefined, 'scripts are sent uncompressed (see content_type)');
    assert.equal((await request(server.port, { path: '/inside.js' })).status, 200);
    const attempts = [
      '/../secret.txt', '/sub/../../secret.txt', '/%2e%2e/secret.txt', '/%2E%2E/secret.txt', '/sub/%2e%2e/%2e%2e/secret.txt',
      '/..%2fsecret.txt', '/..%5csecret.txt', '/%2e%2e%2f%2e%2e%2fetc%2fpasswd', '/../../../../etc/passwd',
      '//etc/passwd', '/%2fetc%2fpasswd', '/leak.txt', '/up/secret.txt', '/.hidden',
      '/sub', '/sub/', '/index.html%00.png', '/./index.html', '/sub//page.js', '/%252e%252e/secret.txt',
    ];
    for (const target of attempts) {
      const r = await request(server.port, { path: target });
      assert.ok(r.status === 404 || r.status === 400, `${target}: ${r.status}`);
      assert.ok(!r.data.toString().includes('SECRET') && !r.data.toString().includes('root:'), target);
    }
    // Absolute-form request targets name the same paths.
    const abs = await request(server.port, { path: `http://127.0.0.1:${server.port}/../secret.txt` });
    assert.ok(!abs.data.toString().includes('SECRET'));
  });

  test('the server still serves after all of the above', async () => {
    const r = await postAdapt(server.port, { params: { bump: 0.25 } });
    assert.equal(r.status, 200);
    assert.equal(decodeMesh(r.data).stats.parameters.bump, 0.25);
    assert.equal((await request(server.port, { path: '/api/model' })).status, 200);
  });
});

// A MODEL whose file names its base polyhedron ("base", relative to the file) is adapted over
// that mesh when no --base is given: a square in the middle of (u,v), not the unit square.
describe('a model with its own base', () => {
  let own, dir;
  before(async () => {
    dir = fs.mkdtempSync(path.join(os.tmpdir(), 'adm-serve-base-'));
    fs.mkdirSync(path.join(dir, 'meshes'));
    const corners = [[0.25, 0.25], [0.75, 0.25], [0.75, 0.75], [0.25, 0.75]];
    fs.writeFileSync(path.join(dir, 'meshes', 'middle.obj'),
                     corners.map(([u, v]) => `v ${u} ${v} 0\nvt ${u} ${v}\n`).join('') + 'f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n');
    fs.writeFileSync(path.join(dir, 'model.json'), JSON.stringify({
      format: 'adm-model', version: 1, base: 'meshes/middle.obj',
      parameters: [{ name: 'lift', default: 0, min: 0, max: 1 }],
      fields: [{ name: 'up', kind: 'constant', value: [0, 0, 1] },
               { name: 'bump', kind: 'falloff', region: { kind: 'points', points: [[0.5, 0.5]] }, radius: 0.2,
                 direction: 'up' }],
      nodes: [{ name: 'flat', kind: 'constant', field: 'up' },
              { name: 'raised', kind: 'add_vector', input: 'flat', parameter: 'lift', field: 'bump' }],
      output: 'raised',
    }));
    own = await startServer([path.join(dir, 'model.json'), '--web-root', root]);
  });
  after(async () => {
    const { code } = await own.stop('SIGTERM');
    assert.equal(code, 0, own.stderr());
    fs.rmSync(dir, { recursive: true, force: true });
  });

  test('is adapted over it', async () => {
    const r = await postAdapt(own.port, { strategy: 'uniform', thresholds: { depth: 3 }, params: { lift: 1 } });
    assert.equal(r.status, 200, String(r.data));
    const m = decodeMesh(r.data);
    assert.ok(m.nf > 0);
    for (let k = 0; k < 2 * m.nv; ++k)
      assert.ok(m.uv[k] >= 0.25 && m.uv[k] <= 0.75, `(u,v) component ${m.uv[k]} is outside the base's square`);
  });
});
