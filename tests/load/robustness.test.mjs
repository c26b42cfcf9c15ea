// adm serve against slow, rude and hostile clients, over real sockets on loopback
// (docs/reliability.md, "The server"): a client sending a byte a second is cut off while the
// others are served; connections beyond the cap are closed; a forged Host gets 403 and an
// oversized header 400; clients that vanish mid-answer do not hurt it; SIGINT and SIGTERM
// during requests stop it cleanly (exit 0).
import assert from 'node:assert/strict';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';

import { postAdapt, request, startServer } from '../browser/support.mjs';

const examples = path.resolve(path.dirname(new URL(import.meta.url).pathname), '..', '..', 'examples', 'models');
const webRoot = fs.mkdtempSync(path.join(os.tmpdir(), 'adm-robust-'));
fs.writeFileSync(path.join(webRoot, 'index.html'), '<title>root</title>');
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function serve(extra = []) {
  return startServer([path.join(examples, 'bumps.json'), '--web-root', webRoot, ...extra]);
}

/// A raw connection; resolves `closed` when the server closes it.
function connect(port) {
  const socket = net.connect(port, '127.0.0.1');
  socket.on('error', () => {});
  const closed = new Promise((resolve) => socket.on('close', () => resolve(Date.now())));
  const open = new Promise((resolve) => socket.on('connect', resolve));
  return { socket, closed, open };
}

async function stopCleanly(server, signal = 'SIGTERM') {
  const { code, signal: died } = await server.stop(signal);
  assert.equal(died, null, `adm serve died of ${died}: ${server.stderr()}`);
  assert.equal(code, 0, server.stderr());
}

after(() => fs.rmSync(webRoot, { recursive: true, force: true }));

describe('slow clients', () => {
  let server;
  before(async () => { server = await serve(['--request-timeout', '2', '--max-connections', '16']); });
  after(() => stopCleanly(server));

  test('a client sending a byte a second is cut off, and the others are served meanwhile', async () => {
    const request_ = `GET /api/model HTTP/1.1\r\nHost: 127.0.0.1:${server.port}\r\nX-Slow: ${'z'.repeat(200)}\r\n\r\n`;
    const slow = Array.from({ length: 6 }, () => connect(server.port));
    await Promise.all(slow.map((s) => s.open));
    const started = Date.now();
    let sent = 0, stop = false;
    const drip = (async () => {
      while (!stop && sent < request_.length) {
        for (const s of slow) if (!s.socket.destroyed) s.socket.write(request_[sent]);
        ++sent;
        await sleep(1000);
      }
    })();
    // While they drip, ordinary requests are answered.
    for (let i = 0; i < 10; ++i) {
      const r = await request(server.port, { path: '/api/model' });
      assert.equal(r.status, 200);
      const a = await postAdapt(server.port, { strategy: 'uniform', thresholds: { depth: 2 } });
      assert.equal(a.status, 200);
    }
    // Each slow one is closed by the server long before its request could be complete
    // (a bound for the test, not a measurement: --request-timeout is 2 s).
    const closedAt = await Promise.race([Promise.all(slow.map((s) => s.closed)), sleep(30000).then(() => null)]);
    stop = true;
    await drip;
    assert.ok(closedAt, 'the slow clients were not cut off within 30 s');
    assert.ok(sent < request_.length, 'a slow client got its whole request through');
    for (const t of closedAt) assert.ok(t - started < 30000);
  });

  test('connections beyond the cap are closed, and the server serves again afterwards', async () => {
    const local = await serve(['--request-timeout', '60', '--max-connections', '4']);
    try {
      const idle = Array.from({ length: 10 }, () => connect(local.port));
      await Promise.all(idle.map((s) => s.open));
      let closed = 0;
      idle.forEach((s) => s.closed.then(() => ++closed));
      // The watch closes the 6 beyond the cap within a scan or two (100 ms each); idle
      // connections within it would wait for cpp-httplib's 5 s keep-alive timeout.
      await sleep(2000);
      assert.ok(closed >= 6, `${closed} of 10 idle connections closed after 2 s with a cap of 4`);
      for (const s of idle) s.socket.destroy();
      await sleep(300);
      assert.equal((await request(local.port, { path: '/api/model' })).status, 200);
    } finally {
      await stopCleanly(local);
    }
  });

  test('a forged Host gets 403, a header line over 8 KiB 400, a form post 415', async () => {
    const forged = await request(server.port, { path: '/api/model', headers: { Host: 'evil.example:80' } });
    assert.equal(forged.status, 403);
    assert.equal(forged.json.field, 'host');
    assert.equal(forged.headers['access-control-allow-origin'], undefined);
    const big = await request(server.port, { path: '/api/model', headers: { 'X-Big': 'y'.repeat(9000) } });
    assert.equal(big.status, 400);
    const form = await request(server.port, { method: 'POST', path: '/api/adapt', body: 'a=1',
                                              headers: { 'Content-Type': 'application/x-www-form-urlencoded' } });
    assert.equal(form.status, 415);
    assert.equal(form.json.field, 'content-type');
    assert.equal((await request(server.port, { path: '/api/model' })).status, 200);
  });
});

describe('rude clients and signals', () => {
  test('clients that disconnect mid-answer do not hurt the server', async () => {
    const server = await serve();
    try {
      const body = JSON.stringify({ strategy: 'uniform', thresholds: { depth: 9 }, max_faces: 250000 });
      for (let i = 0; i < 20; ++i) {
        const c = connect(server.port);
        await c.open;
        c.socket.write(`POST /api/adapt HTTP/1.1\r\nHost: 127.0.0.1:${server.port}\r\nContent-Type: application/json\r\n` +
                       `Content-Length: ${Buffer.byteLength(body)}\r\n\r\n${body}`);
        // Gone after the first bytes of the answer, or before any for every other one.
        if (i % 2 === 0) await new Promise((resolve) => c.socket.once('data', resolve));
        c.socket.destroy();
      }
      const r = await postAdapt(server.port, { strategy: 'uniform', thresholds: { depth: 3 } });
      assert.equal(r.status, 200);
    } finally {
      await stopCleanly(server);
    }
  });

  for (const signal of ['SIGINT', 'SIGTERM']) {
    test(`${signal} during requests stops it cleanly`, async () => {
      const server = await serve();
      const inflight = Array.from({ length: 12 }, (_, i) =>
        postAdapt(server.port, { strategy: 'contour', thresholds: { avg_error: 1e-4 + i * 1e-5 }, max_faces: 60000 })
          .then((r) => r.status, (e) => e.code));
      await sleep(300);
      await stopCleanly(server, signal);
      assert.match(server.stderr(), new RegExp(`stopped \\(${signal}\\)`));
      for (const outcome of await Promise.all(inflight))
        assert.ok(outcome === 200 || typeof outcome === 'string', `a request ended with ${outcome}`);
    });
  }
});
