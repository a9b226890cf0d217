// hardline wire protocol, version 1 (protocol/PROTOCOL.md), for the browser viewer.
// Pure functions, no DOM: node imports this module too (tests/web/protocol.test.mjs checks
// it against protocol/vectors/, the golden vectors the C++ codec is tested with).

export const PROTOCOL_VERSION = 1;
export const FRAME_HEADER_SIZE = 64;
export const FRAME_MAGIC = [0x48, 0x4c, 0x46, 0x52]; // "HLFR"
export const ENCODINGS = { 1: 'jpeg', 2: 'png' };
export const FLAG_REFINE = 1;
export const FLAG_CONVERGED = 2;
export const FLAG_LATE = 4;

export const MODES = ['full', 'adaptive', 'pattern', 'subsample'];
export const VIEWS = ['color', 'mask', 'featurebuf'];
export const SHADINGS = ['scivis', 'fast', 'primary'];
export const TF_PRESETS = ['ct-bone', 'ct-skin', 'ct-soft-tissue'];
export const MAX_TF_POINTS = 64;
export const FEATURE_NAMES = ['contours', 'silhouettes', 'suggestive', 'highlights', 'ridges', 'valleys'];
// The engine's defaults (kernels/featurebuf FeaturePriorities, kernels/sampling PriorityMap).
export const DEFAULT_FEATURES = { contours: 1, silhouettes: 1, suggestive: 0.5, highlights: 0.5, ridges: 0.6, valleys: 0.5 };
export const ALPHA_NAMES = ['a00', 'a10', 'a01', 'a11', 'a20', 'a02'];
export const DEFAULT_ALPHA = [-0.55, 0.5, 1, 0, 0, 0];
// Volume scenes weigh the pattern more (the server's default for them; README: adaptive sampling).
export const DEFAULT_ALPHA_VOLUME = [-0.825, 0.25, 1.5, 0, 0, 0];

export const DEFAULT_LIMITS = Object.freeze({
  max_width: 4096, max_height: 4096, max_message_bytes: 65536,
  min_fps: 1, max_fps: 240, min_deadline_ms: 1, max_deadline_ms: 60000,
});

// Error names and their WebSocket close codes (PROTOCOL.md "Error codes").
export const CLOSE_CODES = {
  malformed_json: 4001, unknown_type: 4002, invalid_field: 4003, invalid_camera: 4004,
  unexpected_message: 4005, unsupported_version: 4006, message_too_large: 4009, unauthorized: 4010,
  invalid_scene_name: 4011, limit_exceeded: 4013, too_many_sessions: 4029,
  deadline_too_short: 4022, overloaded: 4030, forbidden: 4008, rate_limited: 4031, unknown_scene: 4040,
  scene_not_ready: 4041, scene_exists: 4042, not_found: 4044, method_not_allowed: 4045,
  internal: 4500, shutting_down: 1001,
};

// The errors a retry of the same request may cure (PROTOCOL.md's "retry" column); the
// others wait for the user to change something.
export const RETRYABLE = new Set(['scene_not_ready', 'too_many_sessions', 'overloaded', 'rate_limited',
  'shutting_down', 'internal']);

export class ProtocolError extends Error {
  constructor(code, message) {
    super(message);
    this.name = 'ProtocolError';
    this.code = code;
  }
}
const invalid = (m) => { throw new ProtocolError('invalid_field', m); };
const badCamera = (m) => { throw new ProtocolError('invalid_camera', m); };

// --- frame messages (server -> client, binary) ---

function u64(view, offset) {
  const v = view.getBigUint64(offset, true);
  return v <= BigInt(Number.MAX_SAFE_INTEGER) ? Number(v) : v;
}

// Decodes a binary frame message (ArrayBuffer, TypedArray or DataView). Returns
// {header, payload} (payload: a Uint8Array view of the image bytes); throws ProtocolError
// exactly where PROTOCOL.md says a decoder refuses.
export function decodeFrame(data) {
  let bytes;
  if (data instanceof ArrayBuffer) bytes = new Uint8Array(data);
  else if (ArrayBuffer.isView(data)) bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  else throw new TypeError('decodeFrame wants an ArrayBuffer or a typed array');
  if (bytes.length < FRAME_HEADER_SIZE)
    throw new ProtocolError('invalid_field', `frame header: message of ${bytes.length} bytes is shorter than the 64-byte header`);
  for (let i = 0; i < 4; ++i)
    if (bytes[i] !== FRAME_MAGIC[i]) throw new ProtocolError('invalid_field', "frame header: bad magic (expected 'HLFR')");
  const v = new DataView(bytes.buffer, bytes.byteOffset, FRAME_HEADER_SIZE);
  const version = v.getUint16(4, true);
  if (version !== PROTOCOL_VERSION) throw new ProtocolError('unsupported_version', `frame header: version ${version}`);
  const headerSize = v.getUint16(6, true);
  if (headerSize !== FRAME_HEADER_SIZE) throw new ProtocolError('invalid_field', `frame header: header size ${headerSize}, expected 64`);
  const encodingByte = v.getUint8(36);
  const encoding = ENCODINGS[encodingByte];
  if (!encoding) throw new ProtocolError('invalid_field', `frame header: unknown encoding ${encodingByte}`);
  const header = {
    version,
    frame_id: u64(v, 8),
    camera_seq: u64(v, 16),
    width: v.getUint32(24, true),
    height: v.getUint32(28, true),
    payload_size: v.getUint32(32, true),
    encoding,
    flags: v.getUint8(37),
    frame_ms: v.getFloat32(40, true),
    trace_ms: v.getFloat32(44, true),
    encode_ms: v.getFloat32(48, true),
    deadline_ms: v.getFloat32(52, true),
    traced_share: v.getFloat32(56, true),
    pass: v.getUint32(60, true),
  };
  if (header.payload_size !== bytes.length - FRAME_HEADER_SIZE)
    throw new ProtocolError('invalid_field',
      `frame header: payload size ${header.payload_size} but ${bytes.length - FRAME_HEADER_SIZE} bytes follow the header`);
  header.refine = (header.flags & FLAG_REFINE) !== 0;
  header.converged = (header.flags & FLAG_CONVERGED) !== 0;
  header.late = (header.flags & FLAG_LATE) !== 0;
  return { header, payload: bytes.subarray(FRAME_HEADER_SIZE) };
}

export function mimeType(encoding) {
  return encoding === 'png' ? 'image/png' : 'image/jpeg';
}

// --- client -> server text messages ---
// parseClientMessage mirrors the server's parser (protocol/src/messages.cpp): it returns the
// message with its defaults filled in, or throws the ProtocolError the server would send.
// The builders below run every message they make through it, so the viewer never sends
// something the server refuses.

const has = (o, k) => Object.prototype.hasOwnProperty.call(o, k);
const isObject = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);

function number(v, name, lo, hi) {
  if (typeof v !== 'number') invalid(`'${name}' must be a number`);
  if (!Number.isFinite(v) || v < lo || v > hi) invalid(`'${name}' = ${v} is outside [${lo}, ${hi}]`);
  return v;
}
function integer(v, name, lo, hi) {
  if (typeof v !== 'number' || !Number.isFinite(v) || !Number.isInteger(v)) invalid(`'${name}' must be an integer`);
  if (v < lo || v > hi) invalid(`'${name}' = ${v} is outside [${lo}, ${hi}]`);
  return v;
}
function string(v, name, maxLen = 1024) {
  if (typeof v !== 'string') invalid(`'${name}' must be a string`);
  if (v.length > maxLen) invalid(`'${name}' is longer than ${maxLen} characters`);
  return v;
}
function choice(v, name, choices) {
  const s = string(v, name, 64);
  if (!choices.includes(s)) invalid(`'${name}' = '${s}' is not one of ${choices.join(', ')}`);
  return s;
}

export function validSceneName(name) {
  if (typeof name !== 'string') return false;
  if (name.startsWith('builtin:')) name = name.slice(8);
  if (name.length === 0 || name.length > 64 || name[0] === '.') return false;
  if (!/^[A-Za-z0-9_.-]+$/.test(name)) return false;
  return !name.includes('..');
}

function sizeFields(obj, out, limits, required) {
  if (required && (!has(obj, 'width') || !has(obj, 'height'))) invalid("'width' and 'height' are required");
  if (has(obj, 'width')) out.width = integer(obj.width, 'width', 1, 2 ** 30);
  if (has(obj, 'height')) out.height = integer(obj.height, 'height', 1, 2 ** 30);
  if (out.width > limits.max_width || out.height > limits.max_height)
    throw new ProtocolError('limit_exceeded', `${out.width}x${out.height} is over the limit of ${limits.max_width}x${limits.max_height}`);
}

function camNumber(obj, name, fallback) {
  if (!has(obj, name)) return fallback;
  const v = obj[name];
  if (typeof v !== 'number' || !Number.isFinite(v)) badCamera(`camera '${name}' must be a finite number, got ${JSON.stringify(v)}`);
  return v;
}
function camVec3(obj, name, fallback, required) {
  if (!has(obj, name)) {
    if (required) badCamera(`camera '${name}' is required`);
    return fallback;
  }
  const v = obj[name];
  if (!Array.isArray(v) || v.length !== 3) badCamera(`camera '${name}' must be [x, y, z]`);
  for (const c of v)
    if (typeof c !== 'number' || !Number.isFinite(c)) badCamera(`camera '${name}' must hold three finite numbers`);
  return [v[0], v[1], v[2]];
}

// Checks a camera in its normalized form (as parseCamera returns it).
export function validateCamera(cam) {
  if (cam.orbit) {
    const o = cam.orbit;
    if (![o.azimuth, o.elevation, o.distance, cam.fov].every(Number.isFinite)) badCamera('camera has a non-finite value');
    if (o.distance <= 0 || o.distance > 1e6) badCamera('orbit distance must be in (0, 1e6]');
    if (Math.abs(o.elevation) >= 90) badCamera('orbit elevation must be inside (-90, 90)');
  } else {
    const { eye, target, up } = cam;
    for (let i = 0; i < 3; ++i)
      for (const v of [eye[i], target[i], up[i]])
        if (!Number.isFinite(v) || Math.abs(v) > 1e18) badCamera('camera has a non-finite value');
    const d = [target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]];
    const dl = Math.hypot(...d);
    const ul = Math.hypot(...up);
    if (!(dl > 0)) badCamera('camera eye equals target');
    if (!(ul > 0)) badCamera('camera up is zero');
    const c = [d[1] * up[2] - d[2] * up[1], d[2] * up[0] - d[0] * up[2], d[0] * up[1] - d[1] * up[0]];
    if (Math.hypot(...c) <= 1e-6 * dl * ul) badCamera('camera up is parallel to the view direction');
  }
  if (!Number.isFinite(cam.fov) || cam.fov <= 0 || cam.fov >= 180) badCamera('camera fov must be inside (0, 180) degrees');
  return cam;
}

// CAMERA (orbit or look-at) -> its normalized form, defaults filled in.
export function parseCamera(v) {
  if (!isObject(v)) badCamera("'camera' must be an object");
  let cam;
  if (has(v, 'eye') || has(v, 'target')) {
    if (has(v, 'orbit')) badCamera("camera: give either 'orbit' or 'eye'/'target', not both");
    cam = {
      eye: camVec3(v, 'eye', [0, 0, 0], true),
      target: camVec3(v, 'target', [0, 0, 0], true),
      up: camVec3(v, 'up', [0, 1, 0], false),
      fov: camNumber(v, 'fov', 40),
    };
  } else if (has(v, 'orbit')) {
    if (!isObject(v.orbit)) badCamera("camera 'orbit' must be an object");
    cam = {
      orbit: {
        azimuth: camNumber(v.orbit, 'azimuth', 30),
        elevation: camNumber(v.orbit, 'elevation', 20),
        distance: camNumber(v.orbit, 'distance', 2.5),
      },
      fov: camNumber(v, 'fov', 40),
    };
  } else {
    badCamera("camera needs 'orbit' {azimuth, elevation, distance} or 'eye' and 'target'");
  }
  return validateCamera(cam);
}

// SETTINGS -> the fields given, checked (absent fields stay absent: the server keeps them).
export function parseSettings(obj) {
  const s = {};
  if (has(obj, 'mode')) s.mode = choice(obj.mode, 'mode', MODES);
  if (has(obj, 'ray_fraction')) {
    s.ray_fraction = number(obj.ray_fraction, 'ray_fraction', 0, 1);
    if (s.ray_fraction <= 0) invalid("'ray_fraction' must be above 0");
  }
  if (has(obj, 'alpha')) {
    if (!Array.isArray(obj.alpha) || obj.alpha.length !== 6) invalid("'alpha' must be [a00, a10, a01, a11, a20, a02]");
    s.alpha = obj.alpha.map((a, i) => number(a, `alpha[${i}]`, -100, 100));
  }
  if (has(obj, 'features')) {
    if (!isObject(obj.features)) invalid("'features' must be an object {name: priority}");
    s.features = {};
    for (const [k, v] of Object.entries(obj.features)) {
      if (!FEATURE_NAMES.includes(k)) invalid(`'features' has an unknown feature type '${k}'`);
      s.features[k] = number(v, `features.${k}`, 0, 1);
    }
  }
  if (has(obj, 'view')) s.view = choice(obj.view, 'view', VIEWS);
  if (has(obj, 'shading')) s.shading = choice(obj.shading, 'shading', SHADINGS);
  if (has(obj, 'ao_samples')) s.ao_samples = integer(obj.ao_samples, 'ao_samples', 0, 256);
  if (has(obj, 'spp')) s.spp = integer(obj.spp, 'spp', 1, 64);
  if (has(obj, 'jpeg_quality')) s.jpeg_quality = integer(obj.jpeg_quality, 'jpeg_quality', 1, 100);
  if (has(obj, 'encoding')) {
    const e = string(obj.encoding, 'encoding', 16);
    if (e === 'jpeg' || e === 'jpg') s.encoding = 'jpeg';
    else if (e === 'png') s.encoding = 'png';
    else invalid(`encoding '${e}' is not jpeg or png`);
  }
  if (has(obj, 'transfer_function')) s.transfer_function = parseTransferFunction(obj.transfer_function);
  if (has(obj, 'volume_step')) s.volume_step = number(obj.volume_step, 'volume_step', 0.25, 8);
  return s;
}

// A preset name, or {name?, points: [[value, r, g, b, opacity], ...]} (values increasing).
function parseTransferFunction(v) {
  if (typeof v === 'string') return choice(v, 'transfer_function', TF_PRESETS);
  if (!isObject(v)) invalid("'transfer_function' must be a preset name or {\"points\": [...]}");
  const tf = { name: has(v, 'name') ? string(v.name, 'transfer_function.name', 64) : 'custom', points: [] };
  if (!Array.isArray(v.points) || v.points.length < 1 || v.points.length > MAX_TF_POINTS)
    invalid(`'transfer_function.points' must be an array of 1 to ${MAX_TF_POINTS} points [value, r, g, b, opacity]`);
  v.points.forEach((p, i) => {
    const where = `transfer_function.points[${i}]`;
    if (!Array.isArray(p) || p.length !== 5) invalid(`'${where}' must be [value, r, g, b, opacity]`);
    const a = p.map((x, k) => number(x, `${where}[${k}]`, 0, 1));
    if (tf.points.length && !(a[0] > tf.points[tf.points.length - 1][0]))
      invalid(`'${where}': values must be strictly increasing`);
    tf.points.push(a);
  });
  return tf;
}

function parseObject(text, maxBytes) {
  const size = typeof TextEncoder !== 'undefined' ? new TextEncoder().encode(text).length : text.length;
  if (size > maxBytes) throw new ProtocolError('message_too_large', `message of ${size} bytes, limit ${maxBytes}`);
  let j;
  try {
    j = JSON.parse(text);
  } catch {
    throw new ProtocolError('malformed_json', 'message is not valid JSON');
  }
  if (!isObject(j)) throw new ProtocolError('malformed_json', 'message is not a JSON object');
  // JSON.parse turns 1e999 into Infinity; the server's parser refuses it as malformed.
  const finite = (v) => (typeof v === 'number' ? Number.isFinite(v)
    : Array.isArray(v) ? v.every(finite) : isObject(v) ? Object.values(v).every(finite) : true);
  if (!finite(j)) throw new ProtocolError('malformed_json', 'message holds a number out of range');
  return j;
}

function requiredType(j) {
  if (!has(j, 'type')) throw new ProtocolError('unknown_type', "message has no 'type'");
  if (typeof j.type !== 'string') throw new ProtocolError('unknown_type', "'type' must be a string");
  return j.type;
}

export function parseClientMessage(text, limits = DEFAULT_LIMITS) {
  const j = parseObject(text, limits.max_message_bytes);
  const type = requiredType(j);
  if (type === 'hello') {
    const h = { type, protocol: PROTOCOL_VERSION };
    if (has(j, 'protocol')) h.protocol = integer(j.protocol, 'protocol', 0, 2 ** 20);
    if (h.protocol !== PROTOCOL_VERSION)
      throw new ProtocolError('unsupported_version', `protocol ${h.protocol} is not supported (this viewer speaks ${PROTOCOL_VERSION})`);
    if (has(j, 'token')) h.token = string(j.token, 'token', 4096);
    if (!has(j, 'scene')) invalid("'scene' is required");
    h.scene = string(j.scene, 'scene', 256);
    if (!validSceneName(h.scene)) throw new ProtocolError('invalid_scene_name', `scene name ${JSON.stringify(h.scene)} is not a name`);
    h.width = 640;
    h.height = 480;
    sizeFields(j, h, limits, false);
    if (has(j, 'fps')) h.fps = number(j.fps, 'fps', limits.min_fps, limits.max_fps);
    if (has(j, 'deadline_ms')) h.deadline_ms = number(j.deadline_ms, 'deadline_ms', limits.min_deadline_ms, limits.max_deadline_ms);
    if (has(j, 'camera')) h.camera = parseCamera(j.camera);
    if (has(j, 'settings')) {
      if (!isObject(j.settings)) invalid("'settings' must be an object");
      const s = parseSettings(j.settings);
      if (Object.keys(s).length) h.settings = s;
    }
    return h;
  }
  if (type === 'camera') {
    if (!has(j, 'seq')) invalid("'seq' is required");
    const seq = integer(j.seq, 'seq', 0, 2 ** 53);
    if (!has(j, 'camera')) badCamera("'camera' is required");
    return { type, seq, camera: parseCamera(j.camera) };
  }
  if (type === 'viewport') {
    const v = { type };
    sizeFields(j, v, limits, true);
    return v;
  }
  if (type === 'settings') {
    const s = { type };
    if (has(j, 'fps')) s.fps = number(j.fps, 'fps', limits.min_fps, limits.max_fps);
    if (has(j, 'deadline_ms')) s.deadline_ms = number(j.deadline_ms, 'deadline_ms', limits.min_deadline_ms, limits.max_deadline_ms);
    return Object.assign(s, parseSettings(j));
  }
  throw new ProtocolError('unknown_type', `unknown message type '${type}' (hello, camera, viewport, settings)`);
}

// Builders: plain fields in, the JSON text to send out (checked by parseClientMessage, so an
// invalid field throws here rather than costing the session).
function build(msg, limits) {
  const text = JSON.stringify(msg);
  parseClientMessage(text, limits);
  return text;
}
const defined = (o) => Object.fromEntries(Object.entries(o).filter(([, v]) => v !== undefined));

export function helloMessage({ scene, width, height, fps, deadline_ms, camera, settings, token } = {}, limits = DEFAULT_LIMITS) {
  const m = defined({ type: 'hello', protocol: PROTOCOL_VERSION, token, scene, width, height, fps, deadline_ms, camera });
  if (settings && Object.keys(settings).length) m.settings = defined(settings);
  return build(m, limits);
}
export function cameraMessage(seq, camera, limits = DEFAULT_LIMITS) {
  return build({ type: 'camera', seq, camera }, limits);
}
export function viewportMessage(width, height, limits = DEFAULT_LIMITS) {
  return build({ type: 'viewport', width, height }, limits);
}
export function settingsMessage(fields = {}, limits = DEFAULT_LIMITS) {
  return build({ type: 'settings', ...defined(fields) }, limits);
}

// --- server -> client text messages ---
export function parseServerMessage(text) {
  const j = parseObject(text, 16 << 20);
  const type = requiredType(j);
  const need = (k, t) => {
    if (!has(j, k) || typeof j[k] !== t) invalid(`${type}: '${k}' must be a ${t}`);
    return j[k];
  };
  if (type === 'welcome') {
    need('protocol', 'number');
    if (j.protocol !== PROTOCOL_VERSION) throw new ProtocolError('unsupported_version', `server speaks protocol ${j.protocol}`);
    need('session', 'number'); need('scene', 'string'); need('width', 'number'); need('height', 'number');
    need('fps', 'number'); need('deadline_ms', 'number');
    return j;
  }
  if (type === 'stats') {
    need('frames', 'number'); need('fps', 'number');
    return j;
  }
  if (type === 'error') {
    need('code', 'string');
    return j;
  }
  throw new ProtocolError('unknown_type', `unknown server message type '${type}'`);
}
