// The hardline browser viewer: scene picker, one WebSocket session (PROTOCOL.md), frames
// decoded off the main thread (createImageBitmap) and drawn on a canvas at the device pixel
// ratio, input sent at most once per displayed frame, a lost connection shown and retried.
//
// URL options (all optional): ?scene=NAME&fps=30&deadline_ms=D&width=W&height=H (a fixed
// render size instead of the canvas size) &scale=0.5&view=color|mask|featurebuf
// &mode=adaptive&shading=scivis|fast|primary&tf=ct-bone|ct-skin|ct-soft-tissue (volume scenes)&spin=DEG_PER_S
// &ray_fraction=F (each frame traces at most F of its pixels; the deadline still applies); the token goes in the fragment: #token=T.

import * as P from './protocol.js';
import { OrbitCamera, attachControls } from './input.js';
import { Stats, Hud } from './hud.js';

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
const fragment = new URLSearchParams(location.hash.slice(1));
const numParam = (name, fallback) => {
  const v = Number.parseFloat(params.get(name));
  return Number.isFinite(v) ? v : fallback;
};

const state = {
  token: fragment.get('token') || sessionStorage.getItem('hardline-token') || undefined,
  scene: params.get('scene') || null,
  fps: numParam('fps', 30),
  deadline_ms: numParam('deadline_ms', undefined),
  fixedSize: params.has('width') && params.has('height') ? [numParam('width', 640), numParam('height', 480)] : null,
  scale: numParam('scale', 0.5),
  view: params.get('view') || 'color',
  mode: params.get('mode') || 'adaptive',
  shading: params.get('shading') || 'scivis', // the full look: shadows, AO, highlights, glass
  tf: P.TF_PRESETS.includes(params.get('tf')) ? params.get('tf') : 'ct-bone', // volume scenes
  features: { ...P.DEFAULT_FEATURES },
  alpha: null, // null: the scene's default (the server's, by scene kind) until a slider moves
  spin: numParam('spin', 0), // degrees per second of automatic orbit (a turntable)
  ray_fraction: numParam('ray_fraction', undefined), // a cap on each frame's rays, as a share of its pixels
};
if (state.token) sessionStorage.setItem('hardline-token', state.token);
// The token leaves the address bar (and so the history, bookmarks and a shared link) once it
// is kept for the tab.
if (fragment.has('token')) {
  fragment.delete('token');
  const rest = fragment.toString();
  history.replaceState(null, '', location.pathname + location.search + (rest ? `#${rest}` : ''));
}

const canvas = $('view');
const ctx2d = canvas.getContext('2d', { alpha: false });
const camera = new OrbitCamera();
const stats = new Stats();
const hud = new Hud();

// --- connection state ---
let ws = null;
let welcome = null;         // the current session's welcome
let sessionScene = null;    // the scene the current session (and the camera's bounds) is for
let boundsScene = null;
let seq = 0;                // last camera seq sent in this session
const sentAt = new Map();   // camera seq -> performance.now() when sent (0: the hello)
let lastShownSeq = -1;
let viewBySeq = [];         // [seq, view]: the view in effect from that camera seq on
let retryDelay = 500;
let retryTimer = null;
let lastError = null;       // the server's last error message
let connection = 'idle';    // idle | connecting | open | lost | waiting

// --- what to send at the next displayed frame ---
let cameraDirty = false;
let viewportDirty = false;
let pendingSettings = {};
let displayedSinceSend = true;
let lastSendAt = 0;
let renderSize = [640, 480];

// --- frames ---
let latestReceivedId = 0;
let pending = null;          // {bitmap, header} decoded, waiting for the next animation frame
let shown = null;            // {bitmap, header} on the canvas now
let decoding = 0;

const limits = () => (welcome && welcome.limits) || P.DEFAULT_LIMITS;

function setStatus(text, kind = 'info') {
  const el = $('status');
  if (!text) { el.hidden = true; el.textContent = ''; return; }
  el.hidden = false;
  el.className = `status ${kind}`;
  el.textContent = text;
}

function currentSettings() {
  return {
    mode: state.mode,
    view: state.view,
    shading: state.shading,
    transfer_function: state.tf, // ignored by mesh scenes
    ...(state.ray_fraction > 0 && state.ray_fraction <= 1 ? { ray_fraction: state.ray_fraction } : {}),
    features: { ...state.features },
    ...(state.alpha ? { alpha: [...state.alpha] } : {}),
    // The mask and the feature buffer are shown exactly (PNG); the final image as JPEG.
    encoding: state.view === 'color' ? 'jpeg' : 'png',
  };
}
function rateFields() {
  return { fps: state.fps, deadline_ms: state.deadline_ms ?? 1000 / state.fps };
}

// --- canvas size and render size ---
function computeRenderSize() {
  if (state.fixedSize) return state.fixedSize.map((v) => Math.round(v));
  const l = limits();
  const w = Math.max(16, Math.min(l.max_width, Math.round(canvas.width * state.scale)));
  const h = Math.max(16, Math.min(l.max_height, Math.round(canvas.height * state.scale)));
  return [w, h];
}
function resizeCanvas() {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
    if (shown) draw(shown);
  }
  const size = computeRenderSize();
  if (size[0] !== renderSize[0] || size[1] !== renderSize[1]) {
    renderSize = size;
    viewportDirty = true;
  }
}
new ResizeObserver(resizeCanvas).observe(canvas);
window.addEventListener('resize', resizeCanvas);

function draw(frame) {
  const { bitmap, header } = frame;
  ctx2d.fillStyle = '#000';
  ctx2d.fillRect(0, 0, canvas.width, canvas.height);
  // Keep the frame's aspect (a fixed render size may differ from the canvas).
  const s = Math.min(canvas.width / bitmap.width, canvas.height / bitmap.height);
  const w = Math.round(bitmap.width * s), h = Math.round(bitmap.height * s);
  // The mask and feature buffer are per-pixel facts: no smoothing that would invent colours.
  ctx2d.imageSmoothingEnabled = header.view === 'color';
  ctx2d.imageSmoothingQuality = 'low'; // bilinear: 'high' costs a software-raster browser whole frames
  ctx2d.drawImage(bitmap, Math.floor((canvas.width - w) / 2), Math.floor((canvas.height - h) / 2), w, h);
}

// --- the session ---
function connect() {
  clearTimeout(retryTimer);
  retryTimer = null;
  if (ws) { ws.onclose = null; ws.close(1000); ws = null; }
  welcome = null;
  if (!state.scene) return;
  connection = 'connecting';
  setStatus(`Connecting to ${location.host} (${state.scene})…`);
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const sock = new WebSocket(`${proto}//${location.host}/api/stream`);
  sock.binaryType = 'arraybuffer';
  ws = sock;
  seq = 0;
  sentAt.clear();
  lastShownSeq = -1;
  latestReceivedId = 0;
  lastError = null;

  sock.onopen = () => {
    resizeCanvas();
    const hello = {
      scene: state.scene, token: state.token, width: renderSize[0], height: renderSize[1],
      ...rateFields(), settings: currentSettings(),
    };
    // Same scene again (a reconnect): keep the view. A new scene starts at the home view.
    if (boundsScene === state.scene) hello.camera = camera.toProtocol();
    try {
      sock.send(P.helloMessage(hello, limits()));
    } catch (e) {
      setStatus(`Cannot start a session: ${e.message}`, 'error');
      return;
    }
    sessionScene = state.scene;
    sentAt.set(0, performance.now());
    viewBySeq = [[0, state.view]];
    cameraDirty = viewportDirty = false;
    pendingSettings = {};
    displayedSinceSend = true;
  };

  sock.onmessage = (ev) => {
    if (typeof ev.data === 'string') return onText(ev.data);
    onFrame(ev.data);
  };

  sock.onclose = (ev) => {
    if (ws !== sock) return;
    ws = null;
    welcome = null;
    connection = 'lost';
    const why = lastError ? `${lastError.code}: ${lastError.message}`
      : ev.reason ? `${ev.code} ${ev.reason}` : `code ${ev.code}`;
    // Errors that a retry cannot fix wait for the user to change something.
    const permanent = lastError && !P.RETRYABLE.has(lastError.code);
    if (lastError && lastError.code === 'unauthorized') {
      const t = prompt('This server needs a token:');
      if (t) { state.token = t; sessionStorage.setItem('hardline-token', t); return scheduleRetry(why, 0); }
    }
    if (permanent) {
      connection = 'waiting';
      setStatus(`The server refused the session (${why}). Pick another scene or change the settings.`, 'error');
      return;
    }
    scheduleRetry(why);
  };
}

function scheduleRetry(why, delay = retryDelay) {
  clearTimeout(retryTimer);
  const until = performance.now() + delay;
  const show = () => {
    const left = Math.max(0, (until - performance.now()) / 1000);
    setStatus(`Connection lost (${why}). Reconnecting in ${left.toFixed(1)} s…`, 'error');
    if (left > 0) retryTimer = setTimeout(show, 100);
    else connect();
  };
  show();
  retryDelay = Math.min(5000, retryDelay * 2);
}

function onText(text) {
  let m;
  try {
    m = P.parseServerMessage(text);
  } catch (e) {
    console.warn('hardline: bad server message', e);
    return;
  }
  if (m.type === 'welcome') {
    welcome = m;
    connection = 'open';
    retryDelay = 500;
    if (boundsScene !== m.scene && m.bounds) {
      camera.setBounds(m.bounds);
      boundsScene = m.scene;
    }
    $('tf-picker').hidden = !m.volume; // the preset picker only where it does something
    refreshers.forEach((r) => r()); // the α sliders show this scene kind's default
    setStatus(null);
    resizeCanvas();
  } else if (m.type === 'stats') {
    stats.server = m;
  } else if (m.type === 'error') {
    lastError = m;
    setStatus(`${m.code}: ${m.message}`, 'error');
  }
}

function onFrame(buffer) {
  let frame;
  try {
    frame = P.decodeFrame(buffer);
  } catch (e) {
    console.warn('hardline: bad frame', e);
    stats.decodeErrors++;
    return;
  }
  const header = frame.header;
  header.receivedAt = performance.now();
  // Which view the frame shows: settings go out with a camera message (below), so a frame
  // showing camera seq N was made with the settings sent up to N.
  header.view = 'color';
  for (const [s, v] of viewBySeq) if (s <= Number(header.camera_seq)) header.view = v;
  stats.onReceive(header);
  latestReceivedId = Math.max(latestReceivedId, Number(header.frame_id));
  decoding++;
  // Decoded off the main thread; a frame overtaken by a newer one is dropped.
  createImageBitmap(new Blob([frame.payload], { type: P.mimeType(header.encoding) }))
    .then((bitmap) => {
      decoding--;
      if (pending && Number(pending.header.frame_id) > Number(header.frame_id)) { bitmap.close(); return; }
      if (pending) pending.bitmap.close();
      pending = { bitmap, header };
    })
    .catch((e) => {
      decoding--;
      stats.decodeErrors++;
      console.warn('hardline: cannot decode frame', e);
    });
}

// --- once per animation frame: show the newest frame, then send what changed ---
let lastTick = performance.now();
function tick(now) {
  const dt = Math.min(100, now - lastTick);
  lastTick = now;
  if (pending) {
    const frame = pending;
    pending = null;
    draw(frame);
    if (shown && shown !== frame) shown.bitmap.close();
    shown = frame;
    const s = Number(frame.header.camera_seq);
    let latency;
    if (s > lastShownSeq && sentAt.has(s)) {
      latency = now - sentAt.get(s);
      for (const k of sentAt.keys()) if (k <= s) sentAt.delete(k);
    }
    if (s > lastShownSeq) lastShownSeq = s;
    stats.onDisplay(now, latency);
    displayedSinceSend = true;
  }
  if (state.spin && welcome) {
    camera.orbit(state.spin * dt / 1000, 0);
    cameraDirty = true;
  }
  maybeSend(now);
  hud.update(stats, state.fps, now);
  requestAnimationFrame(tick);
}

function maybeSend(now) {
  if (!ws || ws.readyState !== WebSocket.OPEN || !welcome) return;
  const dirty = cameraDirty || viewportDirty || Object.keys(pendingSettings).length > 0;
  if (!dirty) return;
  // At most once per displayed frame; if none comes (a skipped frame), after a while anyway.
  if (!displayedSinceSend && now - lastSendAt < 250) return;
  try {
    if (Object.keys(pendingSettings).length) {
      ws.send(P.settingsMessage(pendingSettings, limits()));
      pendingSettings = {};
      cameraDirty = true; // a new seq marks the frames made with these settings
    }
    if (viewportDirty) {
      ws.send(P.viewportMessage(renderSize[0], renderSize[1], limits()));
      viewportDirty = false;
    }
    if (cameraDirty) {
      seq += 1;
      ws.send(P.cameraMessage(seq, camera.toProtocol(), limits()));
      sentAt.set(seq, now);
      if (viewBySeq[viewBySeq.length - 1][1] !== state.view) viewBySeq.push([seq, state.view]);
      cameraDirty = false;
    }
  } catch (e) {
    setStatus(`Not sent: ${e.message}`, 'error');
    pendingSettings = {};
    cameraDirty = viewportDirty = false;
  }
  displayedSinceSend = false;
  lastSendAt = now;
}

function changeSettings(fields) {
  Object.assign(pendingSettings, fields);
}

// --- scene picker, fed by GET /api/scenes ---
const picker = $('scene');
let scenes = [];
let pollTimer = null;

async function pollScenes() {
  clearTimeout(pollTimer);
  let busy = false;
  try {
    const headers = state.token ? { Authorization: `Bearer ${state.token}` } : {};
    const r = await fetch('/api/scenes', { headers, cache: 'no-store' });
    if (!r.ok) throw new Error(`GET /api/scenes: ${r.status}`);
    scenes = (await r.json()).scenes || [];
    renderPicker();
    busy = scenes.some((s) => s.state === 'queued' || s.state === 'loading' || s.features === 'queued' || s.features === 'building');
    if (!state.scene) {
      const pick = scenes.find((s) => s.origin !== 'builtin' && s.state !== 'error') || scenes.find((s) => s.state === 'ready');
      if (pick) selectScene(pick.name);
    } else if (connection === 'idle' || connection === 'waiting') {
      const s = scenes.find((x) => x.name === state.scene);
      if (s && s.state === 'ready' && connection === 'idle') connect();
      else if (s && s.state === 'ready' && lastError && lastError.code === 'scene_not_ready') connect();
    }
  } catch (e) {
    busy = true; // the server is away: keep asking
  }
  pollTimer = setTimeout(pollScenes, busy ? 500 : 5000);
}

function describe(s) {
  if (s.state === 'ready') {
    const tri = s.triangles ? ` · ${(s.triangles / 1000).toFixed(s.triangles < 10000 ? 1 : 0)}k tris` : '';
    const lines = s.features === 'ready' || s.features === 'none' ? '' : ` · lines ${s.features}`;
    return `${s.name}${tri}${lines}`;
  }
  if (s.state === 'error') return `${s.name} (error)`;
  return `${s.name} (${s.state}${s.step ? `: ${s.step}` : ''}…)`;
}

function renderPicker() {
  const keep = state.scene;
  picker.replaceChildren(...scenes.map((s) => {
    const o = document.createElement('option');
    o.value = s.name;
    o.textContent = describe(s);
    o.disabled = s.state === 'error';
    if (s.state === 'error') o.title = s.error || '';
    return o;
  }));
  if (keep) picker.value = keep;
  const loading = scenes.filter((s) => s.state === 'queued' || s.state === 'loading');
  const building = scenes.filter((s) => s.state === 'ready' && (s.features === 'queued' || s.features === 'building'));
  $('scene-progress').textContent = [
    ...loading.map((s) => `loading ${s.name}${s.step ? ` (${s.step})` : ''}`),
    ...building.map((s) => `${s.name}: feature lines ${s.features} (pattern sampling until then)`),
  ].join(' · ');
  const cur = scenes.find((s) => s.name === state.scene);
  if (cur && (cur.state === 'queued' || cur.state === 'loading') && connection !== 'open')
    setStatus(`Loading ${cur.name}${cur.step ? `: ${cur.step} done` : ''}…`);
}

function selectScene(name) {
  if (!name) return;
  state.scene = name;
  picker.value = name;
  const s = scenes.find((x) => x.name === name);
  const url = new URL(location.href);
  url.searchParams.set('scene', name);
  history.replaceState(null, '', url);
  if (s && s.state !== 'ready') {
    if (ws) { ws.onclose = null; ws.close(1000); ws = null; }
    connection = 'idle';
    renderPicker();
    return; // pollScenes connects once it is ready
  }
  connect();
}
picker.addEventListener('change', () => selectScene(picker.value));

// --- controls ---
const fpsInput = $('fps'), deadlineInput = $('deadline');
fpsInput.value = String(state.fps);
if (state.deadline_ms) deadlineInput.value = String(state.deadline_ms);
const onRate = () => {
  const l = limits();
  const fps = Number.parseFloat(fpsInput.value);
  if (!(fps >= l.min_fps && fps <= l.max_fps)) { fpsInput.value = String(state.fps); return; }
  const d = Number.parseFloat(deadlineInput.value);
  state.fps = fps;
  state.deadline_ms = d >= l.min_deadline_ms && d <= l.max_deadline_ms ? d : undefined;
  if (deadlineInput.value && state.deadline_ms === undefined) deadlineInput.value = '';
  changeSettings(rateFields());
};
fpsInput.addEventListener('change', onRate);
deadlineInput.addEventListener('change', onRate);

const scaleSelect = $('scale');
if ([...scaleSelect.options].some((o) => Number(o.value) === state.scale)) scaleSelect.value = String(state.scale);
scaleSelect.addEventListener('change', () => { state.scale = Number(scaleSelect.value); resizeCanvas(); });

for (const r of document.querySelectorAll('input[name=view]')) {
  r.checked = r.value === state.view;
  r.addEventListener('change', () => {
    if (!r.checked) return;
    state.view = r.value;
    changeSettings({ view: state.view, encoding: state.view === 'color' ? 'jpeg' : 'png' });
  });
}
const spin = $('spin');
spin.checked = state.spin > 0;
spin.addEventListener('change', () => { state.spin = spin.checked ? (numParam('spin', 0) || 30) : 0; });

$('panel-toggle').addEventListener('click', () => { $('panel').hidden = !$('panel').hidden; });
const modeSelect = $('mode'), shadingSelect = $('shading');
modeSelect.value = state.mode;
shadingSelect.value = state.shading;
modeSelect.addEventListener('change', () => { state.mode = modeSelect.value; changeSettings({ mode: state.mode }); });
shadingSelect.addEventListener('change', () => { state.shading = shadingSelect.value; changeSettings({ shading: state.shading }); });
const tfSelect = $('tf');
tfSelect.value = state.tf;
tfSelect.addEventListener('change', () => { state.tf = tfSelect.value; changeSettings({ transfer_function: state.tf }); });

function slider(parent, label, min, max, step, get, set) {
  const row = document.createElement('label');
  row.className = 'slider';
  const name = document.createElement('span');
  name.textContent = label;
  const input = document.createElement('input');
  Object.assign(input, { type: 'range', min, max, step });
  const out = document.createElement('output');
  const refresh = () => { input.value = String(get()); out.textContent = get().toFixed(2); };
  input.addEventListener('input', () => { set(Number(input.value)); out.textContent = Number(input.value).toFixed(2); });
  row.append(name, input, out);
  parent.append(row);
  refresh();
  return refresh;
}
const refreshers = [];
for (const f of P.FEATURE_NAMES)
  refreshers.push(slider($('features'), f, 0, 1, 0.05, () => state.features[f], (v) => {
    state.features[f] = v;
    changeSettings({ features: { ...state.features } });
  }));
const defaultAlpha = () => (welcome && welcome.volume ? P.DEFAULT_ALPHA_VOLUME : P.DEFAULT_ALPHA);
P.ALPHA_NAMES.forEach((a, i) => {
  refreshers.push(slider($('alpha'), `α${a.slice(1)}`, -2, 2, 0.05, () => (state.alpha ?? defaultAlpha())[i], (v) => {
    state.alpha = [...(state.alpha ?? defaultAlpha())];
    state.alpha[i] = v;
    changeSettings({ alpha: [...state.alpha] });
  }));
});
$('reset-sampling').addEventListener('click', () => {
  state.features = { ...P.DEFAULT_FEATURES };
  state.alpha = null;
  refreshers.forEach((r) => r());
  // Explicitly: the session keeps a map it was sent until it is sent another.
  changeSettings({ features: { ...state.features }, alpha: [...defaultAlpha()] });
});

attachControls(canvas, camera, () => { cameraDirty = true; });

// --- for tests and measurements (tests/web/viewer.e2e.mjs) ---
window.hardlineStats = stats;
window.hardline = {
  stats,
  camera,
  get connection() { return connection; },
  get welcome() { return welcome; },
  get lastHeader() { return stats.lastHeader; },
  get lastError() { return lastError; },
  get renderSize() { return renderSize; },
  get shownFrameId() { return shown ? Number(shown.header.frame_id) : 0; },
  get shownHeader() { return shown ? shown.header : null; },
  get sentSeq() { return seq; },
  get cameraDirty() { return cameraDirty; },
  get shownView() { return shown ? shown.header.view : null; },
  summary: () => stats.summary(state.fps),
  reset: () => stats.reset(),
  selectScene,
  setView: (v) => { const r = document.querySelector(`input[name=view][value="${v}"]`); r.checked = true; r.dispatchEvent(new Event('change')); },
};

resizeCanvas();
pollScenes();
if (state.scene) connect();
requestAnimationFrame(tick);
