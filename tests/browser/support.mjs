// Shared by the browser tests: start `adm serve --port 0`, read the URL it prints, stop it;
// raw HTTP requests (paths sent exactly as given); the headless browser.
// Environment (set by tests/CMakeLists.txt): ADM_CLI (the adm executable), ADM_WEB_DIR (web/,
// whose node_modules has playwright-core), ADM_TEST_OUTPUT (screenshots), ADM_DATA_DIR.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';

export function env(name) {
  const value = process.env[name];
  if (!value) throw new Error(`${name} is not set (run the browser tests through ctest)`);
  return value;
}

export function outputDir() {
  const dir = env('ADM_TEST_OUTPUT');
  fs.mkdirSync(dir, { recursive: true });
  return dir;
}

/// Starts adm serve on a free loopback port; resolves {url, child, stderr(), stop(signal)}.
export function startServer(args = []) {
  const child = spawn(env('ADM_CLI'), ['serve', '--port', '0', ...args], { stdio: ['ignore', 'pipe', 'pipe'] });
  let stdout = '', stderr = '';
  const exited = new Promise((resolve) => child.on('exit', (code, signal) => resolve({ code, signal })));
  child.stderr.on('data', (d) => { stderr += d; });
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`adm serve printed no URL in 30 s: ${stdout}${stderr}`)), 30000);
    child.stdout.on('data', (d) => {
      stdout += d;
      const first = stdout.split('\n')[0];
      const m = /^adm serve: listening on (http:\/\/127\.0\.0\.1:(\d+)\/)$/.exec(first);
      if (stdout.includes('\n')) {
        clearTimeout(timer);
        if (!m) return reject(new Error(`unexpected first line: ${first}`));
        resolve({
          url: m[1],
          port: Number(m[2]),
          child,
          stderr: () => stderr,
          async stop(signal = 'SIGTERM') {
            child.kill(signal);
            return exited;
          },
        });
      }
    });
    exited.then(({ code }) => { clearTimeout(timer); reject(new Error(`adm serve exited (${code}): ${stderr}`)); });
  });
}

/// One HTTP request with the path sent byte for byte (no URL normalisation, unlike fetch).
export function request(port, { method = 'GET', path: target = '/', body = null, headers = {} } = {}) {
  return new Promise((resolve, reject) => {
    const req = http.request({ host: '127.0.0.1', port, method, path: target, headers, agent: false }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => {
        const data = Buffer.concat(chunks);
        let json = null;
        if ((res.headers['content-type'] || '').startsWith('application/json')) json = JSON.parse(data.toString('utf8'));
        resolve({ status: res.statusCode, headers: res.headers, data, json });
      });
    });
    req.on('error', reject);
    if (body !== null) req.write(body);
    req.end();
  });
}

/// POST /api/adapt with a Content-Length (as browsers send), or chunked if asked.
export function postAdapt(port, body, { chunked = false } = {}) {
  const text = typeof body === 'string' ? body : JSON.stringify(body);
  const headers = { 'Content-Type': 'application/json' };
  if (!chunked) headers['Content-Length'] = Buffer.byteLength(text);
  return request(port, { method: 'POST', path: '/api/adapt', headers, body: text });
}

/// Decodes POST /api/adapt's binary answer (docs/viewer.md), checking every length.
export function decodeMesh(buf) {
  if (buf.toString('latin1', 0, 4) !== 'ADMM') throw new Error('bad magic');
  const version = buf.readUInt32LE(4), nv = buf.readUInt32LE(8), nf = buf.readUInt32LE(12), s = buf.readUInt32LE(16);
  if (s % 4 !== 0) throw new Error(`stats length ${s} is not a multiple of 4`);
  const stats = JSON.parse(buf.toString('utf8', 20, 20 + s));
  const expected = 20 + s + 4 * (3 * nv + 3 * nv + 2 * nv + 3 * nv + 3 * nf);
  if (buf.length !== expected) throw new Error(`${buf.length} bytes, expected ${expected}`);
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.length);
  let off = 20 + s;
  const take = (Type, n) => { const a = new Type(ab, off, n); off += 4 * n; return a; };
  return { version, nv, nf, stats, positions: take(Float32Array, 3 * nv), normals: take(Float32Array, 3 * nv),
           uv: take(Float32Array, 2 * nv), colors: take(Float32Array, 3 * nv), indices: take(Uint32Array, 3 * nf) };
}

/// playwright-core's chromium, from web/node_modules (installed by scripts/setup).
export function chromium() {
  const web = env('ADM_WEB_DIR');
  const modules = path.join(web, 'node_modules', 'playwright-core');
  if (!fs.existsSync(modules))
    throw new Error(`${modules} is missing: run scripts/setup (it runs npm ci in web/)`);
  return createRequire(path.resolve(web, 'package.json'))('playwright-core').chromium;
}

/// Headless Chromium with WebGL on SwiftShader (software; no GPU needed), no sandbox (CI runs
/// as root).
export function launchBrowser() {
  return chromium().launch({
    executablePath: process.env.ADM_CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
  });
}

/// A page of the viewer at `url`, ready (window.admViewer.ready): its page errors and console
/// errors collected in `problems` (a test asserts it stays empty), and window.__maxInFlight
/// counting the most POST /api/adapt requests the page ever had in flight at once.
export async function openViewer(browser, url, { readyTimeout = 30000, viewport = { width: 1000, height: 640 } } = {}) {
  const page = await browser.newPage({ viewport });
  const problems = [];
  page.on('pageerror', (e) => problems.push(`page error: ${e.message}`));
  page.on('console', (m) => { if (m.type() === 'error') problems.push(`console: ${m.text()}`); });
  await page.addInitScript(() => {
    const original = window.fetch;
    let inFlight = 0;
    window.__maxInFlight = 0;
    window.fetch = async (...args) => {
      const adapt = String(args[0]).includes('api/adapt');
      if (adapt) window.__maxInFlight = Math.max(window.__maxInFlight, ++inFlight);
      try { return await original(...args); } finally { if (adapt) --inFlight; }
    };
  });
  await page.goto(url);
  await page.waitForFunction(() => window.admViewer && window.admViewer.ready, null, { timeout: readyTimeout });
  return { page, problems };
}

/// Landmarks a detector would report for the canonical face itself: its 468 vertices seen from
/// 45 cm by a 512 x 512 camera with the default 63° vertical field of view (docs/vision.md).
export function canonicalLandmarks() {
  const obj = fs.readFileSync(path.join(env('ADM_DATA_DIR'), 'face', 'canonical_face_468.obj'), 'utf8');
  const vertices = obj.split('\n').filter((l) => l.startsWith('v ')).map((l) => l.trim().split(/\s+/).slice(1, 4).map(Number));
  if (vertices.length !== 468) throw new Error(`canonical_face_468.obj has ${vertices.length} vertices, not 468`);
  const f = 256 / Math.tan((63 / 2) * Math.PI / 180), d = 45;
  return {
    format: 'adm-landmarks', version: 1, scheme: 'mediapipe-468', units: 'px',
    image: { width: 512, height: 512, file: 'canonical.png' },
    points: vertices.map(([x, y, z]) => [256 + f * x / (d - z), 256 - f * y / (d - z)]),
  };
}

/// A JSON POST with a Content-Length (as browsers send) to an API path.
export function postJson(port, target, body) {
  const text = typeof body === 'string' ? body : JSON.stringify(body);
  return request(port, { method: 'POST', path: target, body: text,
                         headers: { 'Content-Type': 'application/json', 'Content-Length': Buffer.byteLength(text) } });
}
