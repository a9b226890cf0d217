// The viewer's protocol module (client/web/protocol.js) against the golden vectors the C++
// codec is tested with (protocol/vectors/). Run: node --test tests/web/protocol.test.mjs
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

import * as P from '../../client/web/protocol.js';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');
const vectorsDir = path.join(root, 'protocol/vectors');
const vectors = JSON.parse(readFileSync(path.join(vectorsDir, 'vectors.json'), 'utf8'));
const bin = (file) => new Uint8Array(readFileSync(path.join(vectorsDir, file)));
const hex = (bytes) => Buffer.from(bytes).toString('hex');
const expectCode = (fn, code) => assert.throws(fn, (e) => e instanceof P.ProtocolError && e.code === code);

test('the vectors are protocol version 1', () => {
  assert.equal(vectors.protocol, P.PROTOCOL_VERSION);
});

for (const v of vectors.frames) {
  test(`frame ${v.name} decodes as vectors.json says`, () => {
    const bytes = bin(v.file);
    const { header, payload } = P.decodeFrame(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength));
    for (const [k, want] of Object.entries(v.header)) {
      const got = header[k];
      if (typeof want === 'number' && !Number.isInteger(want)) assert.ok(Math.abs(got - want) <= 1e-6 * Math.max(1, Math.abs(want)), `${k}: ${got} != ${want}`);
      else assert.equal(got, want, k);
    }
    assert.equal(hex(payload), v.payload_hex);
    assert.equal(header.refine, (v.header.flags & 1) !== 0);
    assert.equal(header.converged, (v.header.flags & 2) !== 0);
    assert.equal(header.late, (v.header.flags & 4) !== 0);
    // A typed-array view into a larger buffer decodes the same.
    const padded = new Uint8Array(bytes.length + 8);
    padded.set(bytes, 4);
    assert.deepEqual(P.decodeFrame(padded.subarray(4, 4 + bytes.length)).header, header);
  });
}

for (const v of vectors.invalid_frames) {
  test(`frame ${v.name} is refused with ${v.error}`, () => {
    expectCode(() => P.decodeFrame(bin(v.file)), v.error);
  });
}

for (const v of vectors.client_messages) {
  test(`client message ${v.name}: parsed as the server does`, () => {
    assert.deepEqual(P.parseClientMessage(v.text), v.expect);
  });
  test(`client message ${v.name}: the builder makes it`, () => {
    const e = v.expect;
    let text;
    if (e.type === 'hello') text = P.helloMessage(e);
    else if (e.type === 'camera') text = P.cameraMessage(e.seq, e.camera);
    else if (e.type === 'viewport') text = P.viewportMessage(e.width, e.height);
    else {
      const { type, ...fields } = e;
      text = P.settingsMessage(fields);
    }
    assert.deepEqual(JSON.parse(text), e);
    assert.deepEqual(P.parseClientMessage(text), e);
  });
}

for (const v of vectors.client_errors) {
  test(`client error ${v.name} is ${v.error}`, () => {
    expectCode(() => P.parseClientMessage(v.text), v.error);
  });
}

test('an oversized client message is refused', () => {
  const o = vectors.oversized_message;
  const hello = '{"type":"hello","scene":"bunny"}';
  const text = hello.slice(0, -1) + ' '.repeat(o.limit + 1 - hello.length) + '}';
  assert.equal(text.length, o.limit + 1);
  expectCode(() => P.parseClientMessage(text), o.error);
});

test('builders refuse what the server would refuse', () => {
  expectCode(() => P.helloMessage({ scene: '../etc' }), 'invalid_scene_name');
  expectCode(() => P.cameraMessage(1, { orbit: { azimuth: 0, elevation: 90, distance: 2 } }), 'invalid_camera');
  expectCode(() => P.cameraMessage(1, { eye: [NaN, 0, 0], target: [0, 0, 0] }), 'invalid_camera');
  expectCode(() => P.settingsMessage({ features: { edges: 1 } }), 'invalid_field');
  expectCode(() => P.viewportMessage(5000, 10), 'limit_exceeded');
});

for (const v of vectors.server_messages) {
  test(`server message ${v.name} parses`, () => {
    assert.deepEqual(P.parseServerMessage(v.text), v.expect);
  });
}

test("every error code's close code and retry are PROTOCOL.md's", () => {
  assert.equal(Object.keys(P.CLOSE_CODES).length, vectors.error_codes.length);
  for (const e of vectors.error_codes) {
    assert.equal(P.CLOSE_CODES[e.name], e.close_code, e.name);
    assert.equal(P.RETRYABLE.has(e.name), e.retry, e.name);
  }
});

test('error close codes match the error names of the vectors', () => {
  const err = vectors.server_messages.find((m) => m.name === 'error').expect;
  assert.equal(P.CLOSE_CODES[err.code], err.close_code);
});
