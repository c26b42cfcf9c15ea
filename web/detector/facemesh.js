// The landmark detector's pipeline: BlazeFace face boxes, then MediaPipe's face-mesh network
// (468 landmarks) on square crops re-cropped around its own previous landmarks. The models are
// the TensorFlow.js graph models shipped in npm @vladmandic/human@3.3.6 (models/blazeface.*,
// models/facemesh.*, MIT; the networks are Google's MediaPipe models, Apache-2.0).
//
// Environment-agnostic ES module: no imports. The caller passes the TensorFlow.js namespace
// (`tf`: @tensorflow/tfjs-core or the full package, with a backend set) and the loaded
// GraphModels, so the same code runs in Node (web/detector/detect.mjs) and in a page.
// Only functional ops are used (tfjs-core alone has no chained tensor methods).
//
// Conventions of every result: image pixels, origin at the top-left corner of the image,
// x right, y down (a pixel's centre is at +0.5); z is the network's relative depth in the
// same pixel units as x (MediaPipe's: smaller is closer, arbitrary offset).
//
// The pipeline (docs/vision.md):
//   1. BlazeFace (256 x 256, back-camera variant, 896 anchors): the image letterboxed into a
//      square (black padding), resampled to 256^2, normalised to [-1, 1]; boxes decoded from
//      the anchors (offsets and sizes in input pixels), scores by a sigmoid, greedy
//      non-maximum suppression. The largest face above the score threshold that the
//      face-mesh network confirms (its face-presence score) is used.
//   2. The face-mesh network (192 x 192, input in [0, 1]) on a square crop around the box,
//      enlarged by `detectScale` and turned so that the eyes are level (BlazeFace's eye
//      keypoints). Its output is 468 (x, y, z) in the crop's pixels.
//   3. `refinements` re-crops: a square around the previous landmarks' bounding box (in the
//      frame where the outer eye corners 33 and 263 are level) times `meshScale`, the network
//      run again.
// Crops are resampled here (bilinear, supersampled when the crop shrinks the image), not by
// tf.image ops, so a crop can be turned and the pixels outside the image are black.

export const DETECTOR_SIZE = 256;
export const MESH_SIZE = 192;
export const LANDMARKS = 468;
export const NAME = 'mediapipe-facemesh (@vladmandic/human 3.3.6, tfjs-wasm)';

export const DEFAULTS = Object.freeze({
  refinements: 3,         // re-crops around the previous landmarks
  minScore: 0.5,          // BlazeFace score threshold
  minMeshScore: 0.5,      // the face-mesh network's face-presence threshold on the first crop
  iouThreshold: 0.3,      // non-maximum suppression
  detectScale: 1.5,       // the first crop: the face box's long side times this
  meshScale: 1.5,         // the re-crops: the landmarks' bounding box's long side times this
  rotate: true,           // level the eyes in every crop
  maxTaps: 8,             // supersampling per axis, at most
});

// The outer eye corners (the subject's right, left) and BlazeFace's eye keypoints.
const RIGHT_EYE_OUTER = 33;
const LEFT_EYE_OUTER = 263;
const BLAZE_RIGHT_EYE = 0;
const BLAZE_LEFT_EYE = 1;
const BLAZE_KEYPOINTS = 6;

/// A GraphModel from a model.json (object or text) and its weights (one or more ArrayBuffers
/// or typed arrays, in weightsManifest order), without any network access.
export async function loadGraphModelFromMemory(tf, loadGraphModel, json, weights) {
  const model = typeof json === 'string' ? JSON.parse(json) : json;
  const parts = (Array.isArray(weights) ? weights : [weights]).map((w) =>
    (w instanceof ArrayBuffer ? new Uint8Array(w) : new Uint8Array(w.buffer, w.byteOffset, w.byteLength)));
  const total = parts.reduce((n, p) => n + p.byteLength, 0);
  const data = new Uint8Array(total);
  let offset = 0;
  for (const p of parts) { data.set(p, offset); offset += p.byteLength; }
  const weightSpecs = [];
  for (const group of model.weightsManifest) weightSpecs.push(...group.weights);
  const artifacts = {
    modelTopology: model.modelTopology,
    weightSpecs,
    weightData: data.buffer,
    format: model.format,
    generatedBy: model.generatedBy,
    convertedBy: model.convertedBy,
    signature: model.signature,
    userDefinedMetadata: model.userDefinedMetadata,
  };
  return loadGraphModel(tf.io.fromMemory(artifacts));
}

/// Both models: `files` = {blazeface: {json, weights}, facemesh: {json, weights}}.
/// Resolves {blazeface, facemesh} GraphModels, checked against the shapes this code expects.
export async function loadModels(tf, loadGraphModel, files) {
  const blazeface = await loadGraphModelFromMemory(tf, loadGraphModel, files.blazeface.json, files.blazeface.weights);
  const facemesh = await loadGraphModelFromMemory(tf, loadGraphModel, files.facemesh.json, files.facemesh.weights);
  const inSize = (m) => m.inputs[0].shape.slice(1, 3).join('x');
  if (inSize(blazeface) !== `${DETECTOR_SIZE}x${DETECTOR_SIZE}`) throw new Error(`blazeface: unexpected input ${inSize(blazeface)}`);
  if (inSize(facemesh) !== `${MESH_SIZE}x${MESH_SIZE}`) throw new Error(`facemesh: unexpected input ${inSize(facemesh)}`);
  return { blazeface, facemesh };
}

// ---- resampling ---------------------------------------------------------------------------

/// Resamples `image` ({width, height, data: RGBA bytes}, ImageData-compatible) into a
/// size x size x 3 Float32Array, value = byte * gain + bias, through the affine map
/// crop (a, b) -> image (ox + a ux + b vx, oy + a uy + b vy) in continuous coordinates (crop
/// pixel (i, j) covers [i, i+1] x [j, j+1]). Bilinear, with taps^2 samples per output pixel
/// (a box filter when the crop shrinks the image); outside the image is black.
function resample(image, map, size, gain, bias, maxTaps) {
  const { width: w, height: h, data } = image;
  const { ox, oy, ux, uy, vx, vy } = map;
  const step = Math.max(Math.hypot(ux, uy), Math.hypot(vx, vy));
  const taps = Math.max(1, Math.min(maxTaps, Math.ceil(step - 1e-9)));
  const out = new Float32Array(size * size * 3);
  const inv = 1 / (taps * taps);
  for (let j = 0; j < size; j++) {
    for (let i = 0; i < size; i++) {
      let r = 0, g = 0, b = 0;
      for (let tb = 0; tb < taps; tb++) {
        const cb = j + (tb + 0.5) / taps;
        for (let ta = 0; ta < taps; ta++) {
          const ca = i + (ta + 0.5) / taps;
          // Image continuous coordinates to pixel-centre coordinates.
          const x = ox + ca * ux + cb * vx - 0.5;
          const y = oy + ca * uy + cb * vy - 0.5;
          const x0 = Math.floor(x), y0 = Math.floor(y);
          const fx = x - x0, fy = y - y0;
          for (let dy = 0; dy < 2; dy++) {
            const yy = y0 + dy;
            if (yy < 0 || yy >= h) continue;
            const wy = dy ? fy : 1 - fy;
            for (let dx = 0; dx < 2; dx++) {
              const xx = x0 + dx;
              if (xx < 0 || xx >= w) continue;
              const wgt = wy * (dx ? fx : 1 - fx);
              const k = 4 * (yy * w + xx);
              r += wgt * data[k];
              g += wgt * data[k + 1];
              b += wgt * data[k + 2];
            }
          }
        }
      }
      const o = 3 * (j * size + i);
      out[o] = r * inv * gain + bias;
      out[o + 1] = g * inv * gain + bias;
      out[o + 2] = b * inv * gain + bias;
    }
  }
  return out;
}

/// The affine map of a square crop of `side` image pixels centred at (cx, cy), turned by
/// `angle` (radians, the crop's x axis at that angle from the image's, y down), onto `size`
/// crop pixels.
function cropMap(crop, size) {
  const s = crop.side / size;
  const c = Math.cos(crop.angle), sn = Math.sin(crop.angle);
  const ux = s * c, uy = s * sn, vx = -s * sn, vy = s * c;
  const half = size / 2;
  return { ox: crop.cx - half * (ux + vx), oy: crop.cy - half * (uy + vy), ux, uy, vx, vy };
}

function applyMap(map, a, b) {
  return [map.ox + a * map.ux + b * map.vx, map.oy + a * map.uy + b * map.vy];
}

// ---- BlazeFace ----------------------------------------------------------------------------

let anchorCache = null;
/// BlazeFace's anchors (256 input: 16 x 16 cells x 2 at stride 16, 8 x 8 x 6 at stride 32), in
/// input pixels, cell centres.
function anchors() {
  if (anchorCache) return anchorCache;
  const list = [];
  for (const [stride, count] of [[16, 2], [32, 6]]) {
    const cells = Math.ceil(DETECTOR_SIZE / stride);
    for (let y = 0; y < cells; y++) {
      for (let x = 0; x < cells; x++) {
        for (let n = 0; n < count; n++) list.push([stride * (x + 0.5), stride * (y + 0.5)]);
      }
    }
  }
  anchorCache = list;
  return list;
}

function iou(a, b) {
  const ix = Math.max(0, Math.min(a[2], b[2]) - Math.max(a[0], b[0]));
  const iy = Math.max(0, Math.min(a[3], b[3]) - Math.max(a[1], b[1]));
  const inter = ix * iy;
  const union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
  return union > 0 ? inter / union : 0;
}

/// Runs a graph model on one size x size RGB crop (interleaved floats); its outputs as an
/// array of tensors, which the caller disposes. The input tensor is disposed here.
function execute(tf, model, pixels, size) {
  const input = tf.tensor4d(pixels, [1, size, size, 3], 'float32');
  try {
    const outputs = model.execute(input);
    return Array.isArray(outputs) ? outputs : [outputs];
  } finally {
    tf.dispose(input);
  }
}

/// The faces BlazeFace finds: [{box: [x0, y0, x1, y1], score, keypoints: [[x, y] x 6]}] in
/// image pixels, after non-maximum suppression, the largest box first.
export async function detectFaces(tf, models, image, options = {}) {
  const opt = { ...DEFAULTS, ...options };
  const S = Math.max(image.width, image.height);
  const s = S / DETECTOR_SIZE;
  // Letterbox: the image centred in an S x S square.
  const map = { ox: -(S - image.width) / 2, oy: -(S - image.height) / 2, ux: s, uy: 0, vx: 0, vy: s };
  const pixels = resample(image, map, DETECTOR_SIZE, 1 / 127.5, -1, opt.maxTaps);
  const outputs = execute(tf, models.blazeface, pixels, DETECTOR_SIZE);
  // Four outputs: scores and regressors for the 512 stride-16 anchors and the 384 stride-32.
  const find = (n, d) => outputs.find((t) => t.shape[1] === n && t.shape[2] === d);
  const parts = [find(512, 1), find(512, 16), find(384, 1), find(384, 16)];
  if (parts.some((t) => !t)) {
    const shapes = outputs.map((t) => t.shape.join('x')).join(', ');
    tf.dispose(outputs);
    throw new Error(`blazeface: unexpected outputs ${shapes}`);
  }
  const [s512, r512, s384, r384] = await Promise.all(parts.map((t) => t.data()));
  tf.dispose(outputs);

  const all = anchors();
  const candidates = [];
  for (let k = 0; k < all.length; k++) {
    const big = k < 512;
    const idx = big ? k : k - 512;
    const logit = Math.max(-100, Math.min(100, (big ? s512 : s384)[idx]));
    const score = 1 / (1 + Math.exp(-logit));
    if (!(score >= opt.minScore)) continue;
    const r = big ? r512 : r384;
    const o = 16 * idx;
    const [ax, ay] = all[k];
    const cx = ax + r[o], cy = ay + r[o + 1], bw = r[o + 2], bh = r[o + 3];
    const toImage = (x, y) => [map.ox + x * s, map.oy + y * s];
    const [x0, y0] = toImage(cx - bw / 2, cy - bh / 2);
    const [x1, y1] = toImage(cx + bw / 2, cy + bh / 2);
    if (!(x1 > x0 && y1 > y0)) continue;
    const keypoints = [];
    for (let p = 0; p < BLAZE_KEYPOINTS; p++) keypoints.push(toImage(ax + r[o + 4 + 2 * p], ay + r[o + 5 + 2 * p]));
    candidates.push({ box: [x0, y0, x1, y1], score, keypoints });
  }
  candidates.sort((a, b) => b.score - a.score);
  const kept = [];
  for (const c of candidates) {
    if (kept.every((k) => iou(k.box, c.box) <= opt.iouThreshold)) kept.push(c);
  }
  const area = (b) => (b[2] - b[0]) * (b[3] - b[1]);
  kept.sort((a, b) => area(b.box) - area(a.box));
  return kept;
}

// ---- face mesh ----------------------------------------------------------------------------

/// Runs the face-mesh network on one crop ({cx, cy, side, angle} in image pixels / radians).
/// Resolves {points: [[x, y, z] x 468] in image pixels, score: the network's face-presence
/// confidence in [0, 1]}.
export async function meshCrop(tf, models, image, crop, options = {}) {
  const opt = { ...DEFAULTS, ...options };
  const map = cropMap(crop, MESH_SIZE);
  const pixels = resample(image, map, MESH_SIZE, 1 / 255, 0, opt.maxTaps);
  const outputs = execute(tf, models.facemesh, pixels, MESH_SIZE);
  const meshT = outputs.find((t) => t.shape[t.shape.length - 1] === 3 * LANDMARKS);
  const flagT = outputs.find((t) => t.shape[t.shape.length - 1] === 1);
  if (!meshT || !flagT) {
    const shapes = outputs.map((t) => t.shape.join('x')).join(', ');
    tf.dispose(outputs);
    throw new Error(`facemesh: unexpected outputs ${shapes}`);
  }
  const [raw, flag] = await Promise.all([meshT.data(), flagT.data()]);
  tf.dispose(outputs);
  const zScale = crop.side / MESH_SIZE;
  const points = new Array(LANDMARKS);
  for (let i = 0; i < LANDMARKS; i++) {
    const [x, y] = applyMap(map, raw[3 * i], raw[3 * i + 1]);
    points[i] = [x, y, raw[3 * i + 2] * zScale];
  }
  // The converted model's flag is a probability already when in [0, 1]; else a logit.
  const f = flag[0];
  const score = f >= 0 && f <= 1 ? f : 1 / (1 + Math.exp(-f));
  return { points, score };
}

/// The crop around a face box: square, the long side times `scale`, turned by the eyes' angle.
function cropFromBox(face, scale, rotate) {
  const [x0, y0, x1, y1] = face.box;
  const re = face.keypoints[BLAZE_RIGHT_EYE], le = face.keypoints[BLAZE_LEFT_EYE];
  const angle = rotate ? Math.atan2(le[1] - re[1], le[0] - re[0]) : 0;
  return { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, side: Math.max(x1 - x0, y1 - y0) * scale, angle };
}

/// The crop around landmarks: their bounding box in the frame where the outer eye corners are
/// level, its long side times `scale`.
function cropFromLandmarks(points, scale, rotate) {
  const re = points[RIGHT_EYE_OUTER], le = points[LEFT_EYE_OUTER];
  const angle = rotate ? Math.atan2(le[1] - re[1], le[0] - re[0]) : 0;
  const c = Math.cos(angle), s = Math.sin(angle);
  let a0 = Infinity, a1 = -Infinity, b0 = Infinity, b1 = -Infinity;
  for (const [x, y] of points) {
    const a = c * x + s * y, b = -s * x + c * y;  // image -> the turned frame
    a0 = Math.min(a0, a); a1 = Math.max(a1, a);
    b0 = Math.min(b0, b); b1 = Math.max(b1, b);
  }
  const am = (a0 + a1) / 2, bm = (b0 + b1) / 2;
  return { cx: c * am - s * bm, cy: s * am + c * bm, side: Math.max(a1 - a0, b1 - b0) * scale, angle };
}

const now = () => (typeof performance !== 'undefined' ? performance.now() : Date.now());

/// The whole pipeline on `image` ({width, height, data: RGBA bytes}). Resolves
///   {faces, points, box, score, detectScore, crop, seconds_detect, seconds_mesh}
/// with faces = 0 and points = null when there is no face. faces: BlazeFace's count, less the
/// larger candidates the face-mesh network rejected (face-presence score below minMeshScore on
/// the first crop); the largest confirmed face is used. points: 468 [x, y, z];
/// box: the landmarks' bounding box [x0, y0, x1, y1]; score: the face-mesh network's
/// face-presence confidence on the last crop; detectScore: BlazeFace's for the face used;
/// crop: the last crop {cx, cy, side, angle}.
///
/// Tracking: with options.previous (the previous frame's landmarks, 468 [x, y] or [x, y, z]),
/// the face detector is skipped and the first crop is the one around those landmarks (as a
/// refinement's). If the face-mesh network's face-presence score on it is below minMeshScore
/// (the face moved away or is gone) the whole pipeline runs as without them. tracked tells
/// which happened; faces is then 1.
export async function detect(tf, models, image, options = {}) {
  const opt = { ...DEFAULTS, ...options };
  if (!(Number.isInteger(image.width) && Number.isInteger(image.height) && image.width > 0 && image.height > 0)) {
    throw new Error(`bad image size ${image.width} x ${image.height}`);
  }
  if (!image.data || image.data.length !== 4 * image.width * image.height) {
    throw new Error(`image data has ${image.data ? image.data.length : 0} bytes, not 4 x ${image.width} x ${image.height}`);
  }
  if (!(Number.isInteger(opt.refinements) && opt.refinements >= 0 && opt.refinements <= 16)) {
    throw new Error(`refinements must be an integer in 0 .. 16, not ${opt.refinements}`);
  }
  if (opt.previous !== undefined && opt.previous !== null) {
    const prev = opt.previous;
    if (!Array.isArray(prev) || prev.length !== LANDMARKS ||
        !prev.every((p) => Array.isArray(p) && p.length >= 2 && Number.isFinite(p[0]) && Number.isFinite(p[1]))) {
      throw new Error(`previous must be ${LANDMARKS} [x, y] points`);
    }
    const t0 = now();
    let crop = cropFromLandmarks(prev, opt.meshScale, opt.rotate);
    let mesh = await meshCrop(tf, models, image, crop, opt);
    if (mesh.score >= opt.minMeshScore) {
      for (let r = 0; r < opt.refinements; r++) {
        crop = cropFromLandmarks(mesh.points, opt.meshScale, opt.rotate);
        mesh = await meshCrop(tf, models, image, crop, opt);
      }
      let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
      for (const [x, y] of mesh.points) {
        x0 = Math.min(x0, x); x1 = Math.max(x1, x);
        y0 = Math.min(y0, y); y1 = Math.max(y1, y);
      }
      return { faces: 1, points: mesh.points, box: [x0, y0, x1, y1], score: mesh.score, detectScore: 0, crop,
               seconds_detect: 0, seconds_mesh: (now() - t0) / 1000, tracked: true };
    }
    const { previous, ...rest } = options;  // lost: the whole pipeline
    const full = await detect(tf, models, image, rest);
    full.seconds_mesh += (now() - t0) / 1000 - full.seconds_detect - full.seconds_mesh;
    return full;
  }
  const t0 = now();
  const faces = await detectFaces(tf, models, image, opt);
  const t1 = now();
  const result = { faces: faces.length, points: null, box: null, score: 0, detectScore: 0, crop: null,
                   seconds_detect: (t1 - t0) / 1000, seconds_mesh: 0, tracked: false };
  // The largest face the face-mesh network confirms (a BlazeFace false positive gives a
  // face-presence score near 0; a face near 1).
  let face = null, crop = null, mesh = null, rejected = 0;
  for (const candidate of faces) {
    crop = cropFromBox(candidate, opt.detectScale, opt.rotate);
    mesh = await meshCrop(tf, models, image, crop, opt);
    if (mesh.score >= opt.minMeshScore) { face = candidate; break; }
    rejected++;
  }
  result.faces = faces.length - rejected;
  if (!face) {
    result.seconds_mesh = (now() - t1) / 1000;
    return result;
  }
  for (let r = 0; r < opt.refinements; r++) {
    crop = cropFromLandmarks(mesh.points, opt.meshScale, opt.rotate);
    mesh = await meshCrop(tf, models, image, crop, opt);
  }
  const t2 = now();
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const [x, y] of mesh.points) {
    x0 = Math.min(x0, x); x1 = Math.max(x1, x);
    y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  result.points = mesh.points;
  result.box = [x0, y0, x1, y1];
  result.score = mesh.score;
  result.detectScore = face.score;
  result.crop = crop;
  result.seconds_mesh = (t2 - t1) / 1000;
  return result;
}
