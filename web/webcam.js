// The viewer's webcam mode (docs/viewer.md, "Webcam"): the camera captured with getUserMedia;
// MediaPipe's face mesh run in this page on each frame (detector/facemesh.js, tracking from the
// previous frame's landmarks, the full detector on the first frame, after a loss and every
// kRedetect frames); the landmarks posted to POST /api/track, where adm serve fits, filters and
// re-adapts; the mesh it returns drawn and the sliders moved to the tracked expression. The
// selected individual makes the expressions of the person in front of the camera (retargeting).
//
// Bounded requests: one frame at a time. The loop takes the camera's newest frame only when
// the previous frame's answer is in, so frames the camera delivers meanwhile are dropped (and
// counted), never queued. State for tests: window.admViewer.webcam.

const $ = (id) => document.getElementById(id);

const kRedetect = 30;           // frames between full detections while tracking
const kFpsWindowSeconds = 2;    // the fps shown: frames answered over the last 2 s
const kMaxSide = 640;           // frames larger than this are scaled down before detection
const round3 = (x) => Math.round(x * 1000) / 1000;

function sessionId() {
  const bytes = new Uint8Array(12);
  crypto.getRandomValues(bytes);
  return 'cam-' + Array.from(bytes, (b) => b.toString(16).padStart(2, '0')).join('');
}

export function initWebcam({ viewer, loadDetector, decodeMesh, showMesh, moveSliders, budgetAndCamera }) {
  const state = {
    running: false,
    session: null,
    frames: 0,           // camera frames processed (detected and answered)
    answered: 0,         // POST /api/track answers with a mesh
    tracked: 0,          // of them, frames the server reports tracked
    dropped: 0,          // camera frames presented and never read (presented - frames)
    presented: 0,        // camera frames presented (requestVideoFrameCallback)
    inFlight: 0,         // requests in flight (never above 1)
    maxInFlight: 0,
    fps: 0,              // frames answered per second over the last kFpsWindowSeconds
    detectMs: 0,         // the detector on the last frame
    roundTripMs: 0,      // POST /api/track
    size: null,          // [width, height] of the frames detected
    last: null,          // the last answer's "track" stats
    history: [],         // per answered frame: {time, status, parameters} (the last 2000)
    // Milliseconds spent per stage, summed over the frames: reading the frame, the detector,
    // POST /api/track, decoding and drawing the mesh, waiting for the camera's next frame.
    stageMs: { grab: 0, detect: 0, request: 0, show: 0, wait: 0 },
    lastError: null,
  };
  viewer.webcam = state;

  const button = $('cam-run'), status = $('cam-status'), video = $('cam-video');
  const say = (text, error = false) => {
    status.textContent = text;
    status.classList.toggle('error', error);
  };
  let stream = null, previous = null, sinceDetect = 0, grabbedAt = -1;
  let generation = 0;  // +1 per stop: a loop still finishing a frame after a stop ends there
  const answeredAt = [];
  const canvas = document.createElement('canvas');
  const g = canvas.getContext('2d', { willReadFrequently: true });

  function countPresented() {
    if (!state.running) return;
    state.presented++;
    video.requestVideoFrameCallback(countPresented);
  }

  // Stage 1, in the page: the camera's newest frame, read and detected.
  async function detectFrame(d) {
    const vw = video.videoWidth, vh = video.videoHeight;
    const s = Math.min(1, kMaxSide / Math.max(vw, vh));
    const w = Math.round(vw * s), h = Math.round(vh * s);
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    const time = performance.now() / 1000;
    grabbedAt = state.presented;
    g.drawImage(video, 0, 0, w, h);
    const data = g.getImageData(0, 0, w, h).data;
    state.size = [w, h];
    const t0 = performance.now();
    state.stageMs.grab += t0 - 1000 * time;
    const full = !previous || sinceDetect >= kRedetect;
    const r = await d.mesh.detect(d.tf, d.models, { width: w, height: h, data },
                                  full ? {} : { previous, refinements: 1 });
    state.detectMs = performance.now() - t0;
    state.stageMs.detect += state.detectMs;
    sinceDetect = full || !r.tracked ? 0 : sinceDetect + 1;
    previous = r.points || null;
    const landmarks = r.points ? {
      format: 'adm-landmarks', version: 1, scheme: 'mediapipe-468', units: 'px',
      image: { width: w, height: h, file: 'webcam' }, detector: d.mesh.NAME, faces: r.faces,
      box: r.box.map(round3), score: round3(r.score), points: r.points.map((p) => [round3(p[0]), round3(p[1])]),
    } : null;
    return { time, landmarks, tracking: Boolean(r.tracked) };
  }

  // Stage 2, on the server: fit, filter, re-adapt; the mesh drawn and the sliders moved.
  async function sendFrame(frame) {
    const body = { session: state.session, time: frame.time, landmarks: frame.landmarks, variant: viewer.variant,
                   strategy: viewer.strategy, thresholds: { ...viewer.thresholds }, ...budgetAndCamera() };
    const t1 = performance.now();
    state.inFlight++;
    state.maxInFlight = Math.max(state.maxInFlight, state.inFlight);
    let res, buffer;
    try {
      res = await fetch('api/track', { method: 'POST', headers: { 'Content-Type': 'application/json' },
                                       body: JSON.stringify(body) });
      buffer = await res.arrayBuffer();
    } finally {
      state.inFlight--;
    }
    state.roundTripMs = performance.now() - t1;
    state.stageMs.request += state.roundTripMs;
    state.frames++;
    if (!res.ok) {
      let answer = {};
      try { answer = JSON.parse(new TextDecoder().decode(buffer)); } catch { /* not JSON */ }
      state.lastError = { status: res.status, ...answer };
      say(`${res.status}: ${answer.error || res.statusText}`, true);
      return false;
    }
    const t2 = performance.now();
    const m = decodeMesh(buffer);
    const t = m.stats.track;
    state.answered++;
    if (t.tracked) state.tracked++;
    state.last = t;
    state.lastError = null;
    state.history.push({ time: frame.time, status: t.status, tracked: t.tracked, parameters: t.parameters,
                         pose: t.pose || null });
    if (state.history.length > 2000) state.history.shift();
    const now = performance.now() / 1000;
    answeredAt.push(now);
    while (answeredAt.length && answeredAt[0] < now - kFpsWindowSeconds) answeredAt.shift();
    state.fps = answeredAt.length > 1 ? (answeredAt.length - 1) / (answeredAt[answeredAt.length - 1] - answeredAt[0]) : 0;
    state.dropped = Math.max(0, state.presented - state.frames);
    moveSliders(t.applied);
    showMesh(m);
    $('cam-stat-status').textContent = t.status;
    $('cam-stat-fps').textContent = `${state.fps.toFixed(1)}`;
    $('cam-stat-detect').textContent = `${state.detectMs.toFixed(0)} ms${frame.tracking ? ' (tracking)' : ''}`;
    $('cam-stat-server').textContent = `${(m.stats.server_seconds * 1e3).toFixed(1)} ms`;
    $('cam-stat-dropped').textContent = `${state.dropped} of ${state.presented}`;
    say(`tracking '${t.tracking_variant}', shown as '${m.stats.variant}'`);
    state.stageMs.show += performance.now() - t2;
    return true;
  }

  // The two stages overlap: frame k is detected while frame k - 1 is on the server. A frame is
  // sent only once the previous answer is in (one request in flight); the frames the camera
  // presents meanwhile are never read (dropped, counted).
  async function loop(d, gen) {
    let inFlight = null;
    const live = () => state.running && gen === generation;
    while (live()) {
      try {
        if (video.readyState < 2 || !video.videoWidth) {
          await new Promise((r) => setTimeout(r, 20));
          continue;
        }
        if (state.presented === grabbedAt) {  // the frame read last is still the newest
          const t = performance.now();
          await new Promise((r) => video.requestVideoFrameCallback(() => r()));
          state.stageMs.wait += performance.now() - t;
        }
        const frame = await detectFrame(d);
        if (inFlight) await inFlight;
        if (!live()) break;
        inFlight = sendFrame(frame).catch((e) => {
          state.lastError = { status: 0, error: String(e.message || e) };
          say(String(e.message || e), true);
          return false;
        }).then(async (ok) => {
          if (!ok) await new Promise((r) => setTimeout(r, 200));  // a failing server is not hammered
        });
      } catch (e) {
        state.lastError = { status: 0, error: String(e.message || e) };
        say(String(e.message || e), true);
        await new Promise((r) => setTimeout(r, 200));
      }
    }
    if (inFlight) await inFlight;
  }

  async function start() {
    if (state.running) return;
    if (!navigator.mediaDevices || !navigator.mediaDevices.getUserMedia) {
      say('this browser gives the page no camera (getUserMedia needs http://localhost or https)', true);
      return;
    }
    button.disabled = true;
    try {
      say('loading the detector (TensorFlow.js, wasm)…');
      const d = await loadDetector();
      say('opening the camera…');
      stream = await navigator.mediaDevices.getUserMedia({ video: { width: { ideal: 640 }, height: { ideal: 480 } },
                                                           audio: false });
      video.srcObject = stream;
      await video.play();
      $('webcam').hidden = false;
      state.session = sessionId();
      state.running = true;
      previous = null;
      sinceDetect = 0;
      button.textContent = 'Stop webcam';
      video.requestVideoFrameCallback(countPresented);
      loop(d, generation);
    } catch (e) {
      state.lastError = { status: 0, error: String(e.message || e) };
      say(String(e.message || e), true);
      stop();
    } finally {
      button.disabled = false;
    }
  }

  function stop() {
    state.running = false;
    generation++;
    if (stream) for (const track of stream.getTracks()) track.stop();
    stream = null;
    video.srcObject = null;
    $('webcam').hidden = true;
    button.textContent = 'Start webcam';
  }

  button.addEventListener('click', () => (state.running ? stop() : start()));
  if (!viewer.model.can_fit) {
    button.disabled = true;
    say('this model is not a face: the webcam tracks faces (adm serve without MODEL)');
  }
  return { state, start, stop };
}
