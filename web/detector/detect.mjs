// The landmark detector's Node.js worker (adm::vision::Detector, docs/vision.md): loads the
// models once, then answers one request per frame over stdin / stdout.
//
// Usage: node detect.mjs            (run by adm; it can be driven by hand for debugging)
//
// Protocol (all text UTF-8, lines end in \n):
//   startup -> one line: {"ready": true, "seconds_load": s, "backend": "wasm", "simd": b,
//              "threads": 1, "detector": "..."}, or {"error": "..."} and exit status 1.
//   request <- one JSON header line {"width": W, "height": H, "refinements": N, "previous": P}
//              (N and P optional; P: the previous frame's 468 [x, y] landmarks, to crop around
//              them instead of running the face detector: facemesh.js's detect) followed by
//              exactly 4 W H bytes: RGBA, row 0 at the top.
//   reply   -> one line: {"faces": n, "points": [[x, y, z] x 468] | null, "box": [x0, y0, x1,
//              y1] | null, "score": s, "detect_score": s, "crop": [cx, cy, side, angle],
//              "seconds_detect": s, "seconds_mesh": s, "tracked": b}, or {"error": "..."} (the frame is
//              consumed and the worker goes on; after a header it cannot parse it exits 1).
//   End of input: exit 0.
// Nothing else is written to stdout: console output goes to stderr.
//
// Files: facemesh.js beside this file; the models in ./models/ (the installed layout,
// share/adm/detector/) or ../node_modules/@vladmandic/human/models/ (the source tree, web/);
// TensorFlow.js from the nearest node_modules (Node's own resolution).
import fs from 'node:fs';
import path from 'node:path';
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';

// stdout carries the protocol only: route every console method to stderr before TensorFlow.js
// loads (it logs on import and on backend changes).
for (const method of ['log', 'info', 'warn', 'debug', 'trace']) {
  console[method] = (...args) => process.stderr.write(`${args.map(String).join(' ')}\n`);
}

const here = path.dirname(fileURLToPath(import.meta.url));
const MAX_SIDE = 8192;

function reply(object) {
  return new Promise((resolve, reject) => {
    process.stdout.write(`${JSON.stringify(object)}\n`, (err) => (err ? reject(err) : resolve()));
  });
}

function fail(message) {
  process.stdout.write(`${JSON.stringify({ error: message })}\n`, () => process.exit(1));
}

function modelsDir() {
  const candidates = [path.join(here, 'models'), path.join(here, '..', 'node_modules', '@vladmandic', 'human', 'models')];
  for (const dir of candidates) {
    if (fs.existsSync(path.join(dir, 'facemesh.json')) && fs.existsSync(path.join(dir, 'blazeface.json'))) return dir;
  }
  throw new Error(`the models (blazeface.json, facemesh.json) are in none of ${candidates.join(', ')} (run scripts/setup and rebuild)`);
}

/// Buffered reads from a stream: whole lines and exact byte counts.
class Reader {
  constructor(stream) {
    this.stream = stream;
    this.chunks = [];
    this.length = 0;
    this.ended = false;
    this.waiting = null;
    stream.on('data', (chunk) => { this.chunks.push(chunk); this.length += chunk.length; this.wake(); });
    stream.on('end', () => { this.ended = true; this.wake(); });
    stream.on('error', () => { this.ended = true; this.wake(); });
  }

  wake() {
    if (this.waiting) { const w = this.waiting; this.waiting = null; w(); }
  }

  more() {
    return new Promise((resolve) => { this.waiting = resolve; });
  }

  flatten() {
    if (this.chunks.length > 1) this.chunks = [Buffer.concat(this.chunks, this.length)];
    return this.chunks[0] || Buffer.alloc(0);
  }

  take(n) {
    const all = this.flatten();
    const head = all.subarray(0, n);
    const rest = all.subarray(n);
    this.chunks = rest.length ? [rest] : [];
    this.length = rest.length;
    return head;
  }

  /// The next line without its \n; null at the end of input (an unterminated last line too).
  async line() {
    for (;;) {
      const all = this.flatten();
      const nl = all.indexOf(10);
      if (nl >= 0) { const l = this.take(nl + 1); return l.subarray(0, nl).toString('utf8'); }
      if (this.length > 1 << 16) throw new Error('request header longer than 64 KiB');
      if (this.ended) return null;
      await this.more();
    }
  }

  /// Exactly n bytes, copied into one buffer; null if the input ends first.
  async bytes(n) {
    const out = Buffer.allocUnsafe(n);
    let have = 0;
    for (;;) {
      while (this.chunks.length && have < n) {
        const c = this.chunks[0];
        const k = Math.min(c.length, n - have);
        c.copy(out, have, 0, k);
        have += k;
        if (k === c.length) this.chunks.shift(); else this.chunks[0] = c.subarray(k);
        this.length -= k;
      }
      if (have === n) return out;
      if (this.ended) return null;
      await this.more();
    }
  }
}

async function main() {
  const t0 = performance.now();
  const require = createRequire(import.meta.url);
  let tf, converter;
  try {
    tf = require('@tensorflow/tfjs-core');
    converter = require('@tensorflow/tfjs-converter');
    require('@tensorflow/tfjs-backend-wasm');
  } catch (err) {
    throw new Error(`TensorFlow.js is missing (${err.message.split('\n')[0]}): run scripts/setup and rebuild`);
  }
  const mesh = await import('./facemesh.js');
  // One thread (no worker pool in a short-lived child process); SIMD when the CPU has it.
  tf.env().set('WASM_HAS_MULTITHREAD_SUPPORT', false);
  if (!(await tf.setBackend('wasm'))) throw new Error('the TensorFlow.js wasm backend failed to start');
  await tf.ready();
  const dir = modelsDir();
  const read = (name) => fs.readFileSync(path.join(dir, name));
  const models = await mesh.loadModels(tf, converter.loadGraphModel, {
    blazeface: { json: read('blazeface.json').toString('utf8'), weights: read('blazeface.bin') },
    facemesh: { json: read('facemesh.json').toString('utf8'), weights: read('facemesh.bin') },
  });
  // Warm up both networks so the first frame's times are the steady ones.
  const blank = { width: 64, height: 64, data: new Uint8Array(64 * 64 * 4) };
  await mesh.detectFaces(tf, models, blank);
  await mesh.meshCrop(tf, models, blank, { cx: 32, cy: 32, side: 64, angle: 0 });
  await reply({
    ready: true,
    seconds_load: (performance.now() - t0) / 1000,
    backend: tf.getBackend(),
    simd: Boolean(tf.env().getBool('WASM_HAS_SIMD_SUPPORT')),
    threads: 1,
    detector: mesh.NAME,
  });

  const input = new Reader(process.stdin);
  for (;;) {
    const line = await input.line();
    if (line === null) return;
    if (line.trim() === '') continue;
    let header;
    try {
      header = JSON.parse(line);
    } catch {
      throw new Error(`bad request header (not JSON): ${line.slice(0, 200)}`);
    }
    const { width, height } = header ?? {};
    const sideOk = (v) => Number.isInteger(v) && v >= 1 && v <= MAX_SIDE;
    if (!sideOk(width) || !sideOk(height)) {
      throw new Error(`bad request header: width and height must be integers in 1 .. ${MAX_SIDE}: ${line.slice(0, 200)}`);
    }
    const data = await input.bytes(4 * width * height);
    if (data === null) throw new Error(`input ended inside a ${width} x ${height} frame`);
    const options = {};
    if (header.refinements !== undefined) options.refinements = header.refinements;
    if (header.previous !== undefined) options.previous = header.previous;
    let out;
    try {
      const r = await mesh.detect(tf, models, { width, height, data }, options);
      out = {
        faces: r.faces,
        points: r.points,
        box: r.box,
        score: r.score,
        detect_score: r.detectScore,
        crop: r.crop ? [r.crop.cx, r.crop.cy, r.crop.side, r.crop.angle] : null,
        seconds_detect: r.seconds_detect,
        seconds_mesh: r.seconds_mesh,
        tracked: r.tracked,
      };
    } catch (err) {
      out = { error: String(err && err.message ? err.message : err) };
    }
    await reply(out);
  }
}

// A closed stdout (the parent went away) ends the worker quietly.
process.stdout.on('error', () => process.exit(0));
main().then(() => process.exit(0), (err) => fail(String(err && err.message ? err.message : err)));
