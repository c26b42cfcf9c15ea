// The load test of adm serve (docs/reliability.md, "Load"): loopback only, bounded in time,
// stops by itself. CLIENTS concurrent clients (keep-alive, one connection each) for SECONDS
// seconds after a warm-up, over the bundled face (so POST /api/fit has a face to fit):
//   40 % POST /api/adapt with random valid parameters, strategies and thresholds,
//   25 % GET /api/model, 25 % POST /api/fit (the canonical face's own landmarks, random groups),
//   10 % malformed or oversized requests, each of a kind with its 4xx.
// Every answer is checked: valid requests get 200 and a body that decodes to what was asked,
// malformed ones their status and a JSON error. Reports p50/p99 latency per kind, requests per
// second, and the server's RSS after the warm-up and after the run, which must agree within
// 10 % (no leak, no unbounded cache). Exits 1 on any failure.
// Usage: node tests/load/load.mjs [--seconds 60] [--clients 16] [--warmup 5] [--json FILE]
// Environment: ADM_CLI (the adm executable), ADM_DATA_DIR (data/), ADM_WEB_DIR (web/).
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';

import { decodeMesh, env, startServer } from '../browser/support.mjs';

const args = process.argv.slice(2);
const option = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
};
const seconds = Number(option('seconds', 60));
const clients = Number(option('clients', 16));
const warmup = Number(option('warmup', 5));
const jsonOut = option('json', '');

// A seeded generator: a failing run can be repeated (the seed is printed).
let seed = Number(option('seed', Date.now() % 100000));
const random = () => {
  seed = (seed * 1103515245 + 12345) % 2147483648;
  return seed / 2147483648;
};
const pick = (xs) => xs[Math.floor(random() * xs.length)];
const uniform = (lo, hi) => lo + (hi - lo) * random();

function canonicalLandmarks() {
  const obj = fs.readFileSync(path.join(env('ADM_DATA_DIR'), 'face', 'canonical_face_468.obj'), 'utf8');
  const vertices = obj.split('\n').filter((l) => l.startsWith('v ')).map((l) => l.trim().split(/\s+/).slice(1, 4).map(Number));
  const f = 256 / Math.tan((63 / 2) * Math.PI / 180), d = 45;
  return {
    format: 'adm-landmarks', version: 1, scheme: 'mediapipe-468', units: 'px',
    image: { width: 512, height: 512, file: 'canonical.png' },
    points: vertices.map(([x, y, z]) => [256 + f * x / (d - z), 256 - f * y / (d - z)]),
  };
}

function rssKiB(pid) {
  const status = fs.readFileSync(`/proc/${pid}/status`, 'utf8');
  return Number(/VmRSS:\s+(\d+) kB/.exec(status)[1]);
}

function send(agent, port, { method = 'GET', path: target, body = null, headers = {} }) {
  return new Promise((resolve, reject) => {
    const h = { ...headers };
    if (body !== null && h['Content-Length'] === undefined) h['Content-Length'] = Buffer.byteLength(body);
    const req = http.request({ host: '127.0.0.1', port, method, path: target, headers: h, agent }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => resolve({ status: res.statusCode, headers: res.headers, data: Buffer.concat(chunks) }));
    });
    req.on('error', reject);
    if (body !== null) req.write(body);
    req.end();
  });
}

const server = await startServer();
const pid = server.child.pid;
const port = server.port;
const model = JSON.parse((await send(undefined, port, { path: '/api/model' })).data.toString());
const landmarks = JSON.stringify(canonicalLandmarks());
const json = { 'Content-Type': 'application/json' };

// ---- the requests, each with its check -------------------------------------------------------
function adaptRequest() {
  const variant = pick(model.variants);
  const params = {};
  for (const p of variant.parameters) if (random() < 0.3) params[p.name] = uniform(p.min, p.max);
  const strategy = pick(['contour', 'normals', 'uniform']);
  const thresholds = strategy === 'contour' ? { avg_error: pick([2e-3, 4e-3, 8e-3]) }
    : strategy === 'normals' ? { angle: pick([20, 30, 40]) } : { depth: pick([1, 2, 3]) };
  const body = { variant: variant.name, params, strategy, thresholds, max_faces: 20000 };
  return {
    kind: 'adapt', method: 'POST', path: '/api/adapt', body: JSON.stringify(body), headers: json,
    check(r) {
      if (r.status !== 200) return `status ${r.status}: ${r.data.toString().slice(0, 200)}`;
      const m = decodeMesh(r.data);
      if (m.stats.variant !== variant.name || m.stats.strategy !== strategy) return 'wrong variant or strategy';
      for (const [k, x] of Object.entries(params)) if (m.stats.parameters[k] !== x) return `parameter ${k}`;
      if (!(m.nf > 0) || m.stats.faces > 20000) return `faces ${m.stats.faces}`;
      return null;
    },
  };
}

function modelRequest() {
  return {
    kind: 'model', method: 'GET', path: '/api/model', body: null, headers: {},
    check(r) {
      if (r.status !== 200) return `status ${r.status}`;
      const j = JSON.parse(r.data.toString());
      return j.format === 'adm-viewer' && j.variants.length === model.variants.length ? null : 'wrong description';
    },
  };
}

function fitRequest() {
  const free = pick(['', '&free=pose,camera', '&free=pose,camera,expression']);
  return {
    kind: 'fit', method: 'POST', path: `/api/fit?variant=canonical${free}`, body: landmarks, headers: json,
    check(r) {
      if (r.status !== 200) return `status ${r.status}: ${r.data.toString().slice(0, 200)}`;
      const j = JSON.parse(r.data.toString());
      return j.variant === 'canonical' && j.landmarks_used === 468 && Array.isArray(j.triangles) ? null : 'wrong fit';
    },
  };
}

const malformed = [
  () => ({ body: '{"params": ', status: 400, path: '/api/adapt' }),
  () => ({ body: '{"nonsense": 1}', status: 400, path: '/api/adapt' }),
  () => ({ body: JSON.stringify({ strategy: 'uniform', thresholds: { depth: 99 } }), status: 400, path: '/api/adapt' }),
  () => ({ body: JSON.stringify({ padding: 'x'.repeat(100 * 1024) }), status: 413, path: '/api/adapt' }),
  () => ({ body: '{}', status: 415, path: '/api/adapt', headers: { 'Content-Type': 'text/plain' } }),
  () => ({ body: '{}', status: 403, path: '/api/adapt', headers: { ...json, Host: 'evil.example' } }),
  () => ({ body: '{"format": "adm-landmarks"}', status: 400, path: '/api/fit?variant=canonical' }),
  () => ({ body: landmarks, status: 400, path: '/api/fit?variant=canonical&free=everything' }),
  () => ({ body: null, status: 404, path: '/api/nothing', method: 'GET' }),
  () => ({ body: '[' .repeat(30000), status: 400, path: '/api/adapt' }),
];
function malformedRequest() {
  const m = pick(malformed)();
  return {
    kind: 'malformed', method: m.method || 'POST', path: m.path, body: m.body, headers: m.headers || json,
    check(r) {
      if (r.status !== m.status) return `${m.path}: status ${r.status}, expected ${m.status}`;
      const j = JSON.parse(r.data.toString());
      return typeof j.error === 'string' ? null : 'no JSON error';
    },
  };
}

function nextRequest() {
  const x = random();
  if (x < 0.40) return adaptRequest();
  if (x < 0.65) return modelRequest();
  if (x < 0.90) return fitRequest();
  return malformedRequest();
}

// ---- the clients ----------------------------------------------------------------------------
async function run(durationSeconds, record) {
  const end = Date.now() + durationSeconds * 1000;
  const failures = [];
  const latencies = {};
  let count = 0;
  await Promise.all(Array.from({ length: clients }, async () => {
    const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
    while (Date.now() < end) {
      const q = nextRequest();
      const t0 = process.hrtime.bigint();
      let why;
      try {
        const r = await send(agent, port, q);
        why = q.check(r);
      } catch (e) {
        why = `${e.code || ''} ${e.message}`;
      }
      const ms = Number(process.hrtime.bigint() - t0) / 1e6;
      ++count;
      (latencies[q.kind] ||= []).push(ms);
      if (why) failures.push(`${q.kind} ${q.method} ${q.path}: ${why}`);
    }
    agent.destroy();
  }));
  if (record) return { failures, latencies, count };
  return { failures, latencies: {}, count };
}

const quantile = (xs, p) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length ? s[Math.min(s.length - 1, Math.floor(p * s.length))] : NaN;
};

let failed = false;
try {
  const seedUsed = seed;
  const warm = await run(warmup, false);
  const rssWarm = rssKiB(pid);
  const t0 = Date.now();
  const main = await run(seconds, true);
  const elapsed = (Date.now() - t0) / 1000;
  const rssAfter = rssKiB(pid);
  const all = Object.values(main.latencies).flat();
  const report = {
    seconds, clients, seed: seedUsed, requests: main.count, requests_per_second: main.count / elapsed,
    latency_ms: Object.fromEntries(Object.entries({ all, ...main.latencies }).map(([k, xs]) =>
      [k, { count: xs.length, p50: quantile(xs, 0.5), p99: quantile(xs, 0.99) }])),
    rss_kib: { after_warmup: rssWarm, after_run: rssAfter, change: (rssAfter - rssWarm) / rssWarm },
    failures: warm.failures.length + main.failures.length,
  };
  console.log(JSON.stringify(report, null, 2));
  if (jsonOut) fs.writeFileSync(jsonOut, JSON.stringify(report, null, 2) + '\n');
  for (const f of [...warm.failures, ...main.failures].slice(0, 20)) console.error(`FAILED: ${f}`);
  if (report.failures > 0) failed = true;
  if (Math.abs(report.rss_kib.change) > 0.10) {
    console.error(`FAILED: RSS changed by ${(100 * report.rss_kib.change).toFixed(1)} % between warm-up and the end`);
    failed = true;
  }
  for (const kind of ['adapt', 'model', 'fit', 'malformed'])
    if (!main.latencies[kind]) { console.error(`FAILED: no ${kind} request was made`); failed = true; }
} finally {
  const { code, signal } = await server.stop('SIGTERM');
  if (signal !== null || code !== 0) {
    console.error(`FAILED: adm serve ended with code ${code}, signal ${signal}: ${server.stderr()}`);
    failed = true;
  }
}
process.exit(failed ? 1 : 0);
