// Measures POST /api/adapt round trips as the viewer makes them: a slider swept back and forth
// at a setting that gives about TARGET faces, one request at a time (docs/viewer.md).
// Not a test (timings depend on the machine):
//   ADM_CLI=build/release/bin/adm node tests/browser/roundtrip.mjs [TARGET] [STRATEGY] [MODEL.json]
// (without MODEL, the default face; the slider is jaw_open when the model has it).
import { decodeMesh, postAdapt, request, startServer } from './support.mjs';

const target = Number(process.argv[2] || 20000);
const strategy = process.argv[3] || 'contour';
const server = await startServer(process.argv[4] ? [process.argv[4]] : []);
try {
  // The parameter a slider moves: the face's jaw, else the model's first.
  const model = (await request(server.port, { path: '/api/model' })).json;
  const names = model.parameters.map((p) => p.name);
  const param = names.includes('jaw_open') ? 'jaw_open' : names[0];
  // Find the threshold that gives about `target` faces (bisection on a log scale).
  const name = strategy === 'contour' ? 'avg_error' : strategy === 'normals' ? 'angle' : 'depth';
  let lo = strategy === 'contour' ? 1e-5 : strategy === 'normals' ? 0.5 : 0;
  let hi = strategy === 'contour' ? 0.05 : strategy === 'normals' ? 90 : 16;
  let value = hi, faces = 0;
  for (let i = 0; i < 14; ++i) {
    value = strategy === 'uniform' ? Math.round((lo + hi) / 2) : Math.sqrt(lo * hi);
    const m = decodeMesh((await postAdapt(server.port, { strategy, thresholds: { [name]: value } })).data);
    faces = m.nf;
    if ((strategy === 'uniform') === (faces < target)) lo = value; else hi = value;
    if (Math.abs(faces - target) < 0.1 * target) break;
  }
  const times = [], server_ms = [];
  let last = null;
  for (let i = 0; i < 40; ++i) {
    const x = 0.5 + 0.4 * Math.sin(i / 3);
    const t0 = performance.now();
    const r = await postAdapt(server.port, { strategy, thresholds: { [name]: value }, params: { [param]: x } });
    last = decodeMesh(r.data);
    times.push(performance.now() - t0);
    server_ms.push(last.stats.server_seconds * 1e3);
  }
  const stat = (a) => {
    const s = [...a].sort((x, y) => x - y);
    return `median ${s[s.length >> 1].toFixed(1)} ms, p90 ${s[Math.floor(s.length * 0.9)].toFixed(1)} ms`;
  };
  console.log(`${strategy} ${name}=${value.toPrecision(3)}, moving ${param}: ~${last.nf} faces, ${last.nv} vertices, ` +
              `${(last.positions.byteLength * 2 + last.uv.byteLength + last.indices.byteLength) / 1024 | 0} KiB`);
  console.log(`  round trip (client): ${stat(times)}`);
  console.log(`  server (parse + re-adapt, before encoding): ${stat(server_ms)}`);
} finally {
  await server.stop();
}
