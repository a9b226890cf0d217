#!/usr/bin/env python3
"""Writes the golden vectors of PROTOCOL.md (committed; rerun only when the protocol changes).

An implementation independent of the C++ codec: the frame headers are packed here with
`struct`, and every message's expected parse is written out by hand below.
C++ (tests/unit/protocol_vectors_test.cpp) and the browser tests both read these files.
"""
import json
import os
import re
import struct

HERE = os.path.dirname(os.path.abspath(__file__))

# --- frame headers: '<4sHHQQIIIBBHfffffI' = 64 bytes ---
FMT = '<4sHHQQIIIBBHfffffI'
assert struct.calcsize(FMT) == 64


def pack(h, payload, magic=b'HLFR', version=1, header_size=64, payload_size=None):
    return struct.pack(FMT, magic, version, header_size, h['frame_id'], h['camera_seq'], h['width'], h['height'],
                       len(payload) if payload_size is None else payload_size, h['encoding'], h['flags'], 0,
                       h['frame_ms'], h['trace_ms'], h['encode_ms'], h['deadline_ms'], h['traced_share'],
                       h['pass']) + payload


def f32(x):
    return struct.unpack('<f', struct.pack('<f', x))[0]


frames = []
invalid_frames = []


def frame(name, h, payload, **bad):
    h = dict(h)
    for k in ('frame_ms', 'trace_ms', 'encode_ms', 'deadline_ms', 'traced_share'):
        h[k] = f32(h[k])
    data = pack(h, payload, **{k: v for k, v in bad.items() if k != 'error' and k != 'truncate'})
    if 'truncate' in bad:
        data = data[:bad['truncate']]
    fname = 'frame_' + name + '.bin'
    with open(os.path.join(HERE, fname), 'wb') as f:
        f.write(data)
    if 'error' in bad:
        invalid_frames.append({'name': name, 'file': fname, 'error': bad['error']})
    else:
        h['payload_size'] = len(payload)
        h['encoding'] = {1: 'jpeg', 2: 'png'}[h['encoding']]
        frames.append({'name': name, 'file': fname, 'header': h, 'payload_hex': payload.hex()})


base = dict(frame_id=1, camera_seq=0, width=640, height=480, encoding=1, flags=0, frame_ms=21.5, trace_ms=14.25,
            encode_ms=3.5, deadline_ms=33.333, traced_share=0.125, **{'pass': 0})
jpeg_stub = bytes([0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x10]) + b'JFIF\x00' + bytes([0xFF, 0xD9])
png_stub = bytes([0x89]) + b'PNG\r\n\x1a\n' + bytes(8)
frame('jpeg_first', base, jpeg_stub)
frame('png_converged', dict(base, frame_id=987654321012, camera_seq=4294967301, width=4096, height=4096, encoding=2,
                            flags=3, frame_ms=250.0, trace_ms=240.0, encode_ms=9.75, deadline_ms=0.0,
                            traced_share=1.0, **{'pass': 7}), png_stub)
frame('late_empty_payload', dict(base, frame_id=2, flags=4, frame_ms=40.0), b'')
frame('bad_magic', base, jpeg_stub, magic=b'HLFX', error='invalid_field')
frame('bad_version', base, jpeg_stub, version=2, error='unsupported_version')
frame('bad_header_size', base, jpeg_stub, header_size=48, error='invalid_field')
frame('bad_encoding', dict(base, encoding=9), jpeg_stub, error='invalid_field')
frame('payload_size_mismatch', base, jpeg_stub, payload_size=len(jpeg_stub) + 1, error='invalid_field')
frame('truncated_header', base, jpeg_stub, truncate=40, error='invalid_field')

# --- client messages: text in, expected parse (as JSON, numbers compared by value) or error ---
orbit = {'orbit': {'azimuth': 30, 'elevation': 20, 'distance': 2.5}, 'fov': 40}
client = [
    ('hello_minimal', {'type': 'hello', 'scene': 'bunny'},
     {'type': 'hello', 'protocol': 1, 'scene': 'bunny', 'width': 640, 'height': 480}),
    ('hello_full', {'type': 'hello', 'protocol': 1, 'token': 's3cret', 'scene': 'builtin:default', 'width': 1024,
                    'height': 768, 'fps': 60, 'deadline_ms': 15.5,
                    'camera': {'eye': [0, 1, 5], 'target': [0, 0, 0], 'up': [0, 1, 0], 'fov': 35},
                    'settings': {'mode': 'adaptive', 'alpha': [-0.3, 0.5, 0.5, 0.5, 0, 0],
                                 'features': {'contours': 1, 'ridges': 0.25}, 'view': 'mask', 'shading': 'fast',
                                 'ao_samples': 4, 'jpeg_quality': 80, 'encoding': 'png'},
                    'future_field': 'ignored'},
     {'type': 'hello', 'protocol': 1, 'token': 's3cret', 'scene': 'builtin:default', 'width': 1024, 'height': 768,
      'fps': 60, 'deadline_ms': 15.5, 'camera': {'eye': [0, 1, 5], 'target': [0, 0, 0], 'up': [0, 1, 0], 'fov': 35},
      'settings': {'mode': 'adaptive', 'alpha': [-0.3, 0.5, 0.5, 0.5, 0, 0],
                   'features': {'contours': 1, 'ridges': 0.25}, 'view': 'mask', 'shading': 'fast',
                   'ao_samples': 4, 'jpeg_quality': 80, 'encoding': 'png'}}),
    ('camera_orbit', {'type': 'camera', 'seq': 7, 'camera': {'orbit': {'azimuth': 90, 'elevation': -10,
                                                                       'distance': 3}}},
     {'type': 'camera', 'seq': 7, 'camera': {'orbit': {'azimuth': 90, 'elevation': -10, 'distance': 3}, 'fov': 40}}),
    ('camera_lookat_default_up', {'type': 'camera', 'seq': 8, 'camera': {'eye': [1, 2, 3], 'target': [0, 0, 0]}},
     {'type': 'camera', 'seq': 8, 'camera': {'eye': [1, 2, 3], 'target': [0, 0, 0], 'up': [0, 1, 0], 'fov': 40}}),
    ('viewport', {'type': 'viewport', 'width': 4096, 'height': 4096},
     {'type': 'viewport', 'width': 4096, 'height': 4096}),
    ('settings', {'type': 'settings', 'fps': 24, 'mode': 'full', 'view': 'color', 'ray_fraction': 0.5},
     {'type': 'settings', 'fps': 24, 'mode': 'full', 'view': 'color', 'ray_fraction': 0.5}),
    ('settings_spp', {'type': 'settings', 'spp': 64}, {'type': 'settings', 'spp': 64}),
    ('settings_tf_preset', {'type': 'settings', 'transfer_function': 'ct-skin', 'volume_step': 2},
     {'type': 'settings', 'transfer_function': 'ct-skin', 'volume_step': 2}),
    ('settings_tf_points', {'type': 'settings', 'transfer_function': {
        'points': [[0, 0, 0, 0, 0], [0.4, 1, 0.5, 0.25, 0], [1, 1, 1, 1, 0.75]]}},
     {'type': 'settings', 'transfer_function': {
         'name': 'custom', 'points': [[0, 0, 0, 0, 0], [0.4, 1, 0.5, 0.25, 0], [1, 1, 1, 1, 0.75]]}}),
]
client_errors = [
    ('not_json', '{"type": "hello", scene: bunny}', 'malformed_json'),
    ('nan_literal', '{"type":"camera","seq":1,"camera":{"eye":[NaN,0,0],"target":[0,0,0]}}', 'malformed_json'),
    ('json_array', '[1, 2, 3]', 'malformed_json'),
    ('empty', '', 'malformed_json'),
    ('no_type', '{"scene": "bunny"}', 'unknown_type'),
    ('unknown_type', '{"type": "teleport"}', 'unknown_type'),
    ('type_not_string', '{"type": 5}', 'unknown_type'),
    ('hello_no_scene', '{"type": "hello"}', 'invalid_field'),
    ('hello_bad_version', '{"type": "hello", "protocol": 2, "scene": "bunny"}', 'unsupported_version'),
    ('hello_traversal', '{"type": "hello", "scene": "../../etc/passwd"}', 'invalid_scene_name'),
    ('hello_slash', '{"type": "hello", "scene": "a/b"}', 'invalid_scene_name'),
    ('hello_dotfile', '{"type": "hello", "scene": ".hidden"}', 'invalid_scene_name'),
    ('hello_too_wide', '{"type": "hello", "scene": "bunny", "width": 4097, "height": 16}', 'limit_exceeded'),
    ('hello_zero_height', '{"type": "hello", "scene": "bunny", "width": 16, "height": 0}', 'invalid_field'),
    ('hello_width_string', '{"type": "hello", "scene": "bunny", "width": "640"}', 'invalid_field'),
    ('hello_fps_too_high', '{"type": "hello", "scene": "bunny", "fps": 1000}', 'invalid_field'),
    ('hello_bad_mode', '{"type": "hello", "scene": "bunny", "settings": {"mode": "magic"}}', 'invalid_field'),
    ('hello_bad_feature', '{"type": "hello", "scene": "bunny", "settings": {"features": {"edges": 1}}}',
     'invalid_field'),
    ('camera_null_component', '{"type":"camera","seq":1,"camera":{"eye":[null,0,0],"target":[0,0,0]}}',
     'invalid_camera'),
    ('camera_overflow', '{"type":"camera","seq":1,"camera":{"eye":[1e999,0,0],"target":[0,0,0]}}',
     'malformed_json'),
    ('camera_eye_is_target', '{"type":"camera","seq":1,"camera":{"eye":[1,1,1],"target":[1,1,1]}}',
     'invalid_camera'),
    ('camera_up_parallel', '{"type":"camera","seq":1,"camera":{"eye":[0,5,0],"target":[0,0,0],"up":[0,1,0]}}',
     'invalid_camera'),
    ('camera_fov_180', '{"type":"camera","seq":1,"camera":{"orbit":{"azimuth":0,"elevation":0,"distance":2},'
                       '"fov":180}}', 'invalid_camera'),
    ('camera_negative_distance', '{"type":"camera","seq":1,"camera":{"orbit":{"distance":-1}}}', 'invalid_camera'),
    ('camera_missing', '{"type":"camera","seq":1}', 'invalid_camera'),
    ('camera_no_seq', '{"type":"camera","camera":{"orbit":{}}}', 'invalid_field'),
    ('viewport_missing_height', '{"type":"viewport","width":100}', 'invalid_field'),
    ('settings_bad_fraction', '{"type":"settings","ray_fraction":0}', 'invalid_field'),
    ('settings_spp_zero', '{"type":"settings","spp":0}', 'invalid_field'),
    ('settings_spp_too_many', '{"type":"settings","spp":65}', 'invalid_field'),
    ('settings_bad_encoding', '{"type":"settings","encoding":"gif"}', 'invalid_field'),
    ('settings_tf_unknown_preset', '{"type":"settings","transfer_function":"ct-lungs"}', 'invalid_field'),
    ('settings_tf_not_increasing',
     '{"type":"settings","transfer_function":{"points":[[0.5,1,1,1,1],[0.5,0,0,0,0]]}}', 'invalid_field'),
    ('settings_tf_short_point', '{"type":"settings","transfer_function":{"points":[[0.5,1,1,1]]}}', 'invalid_field'),
    ('settings_tf_opacity_over_1', '{"type":"settings","transfer_function":{"points":[[0.5,1,1,1,2]]}}',
     'invalid_field'),
    ('settings_tf_no_points', '{"type":"settings","transfer_function":{"points":[]}}', 'invalid_field'),
    ('settings_tf_too_many_points', '{"type":"settings","transfer_function":{"points":['
     + ','.join('[%g,1,1,1,1]' % (i / 100) for i in range(65)) + ']}}', 'invalid_field'),
    ('settings_volume_step_zero', '{"type":"settings","volume_step":0}', 'invalid_field'),
]

server = [
    ('welcome', {'type': 'welcome', 'protocol': 1, 'session': 3, 'scene': 'bunny', 'triangles': 69451,
                 'bounds': {'lo': [-0.1, 0.03, -0.06], 'hi': [0.06, 0.19, 0.06]}, 'width': 640, 'height': 480,
                 'fps': 30, 'deadline_ms': 33.25,
                 'limits': {'max_width': 4096, 'max_height': 4096, 'max_message_bytes': 65536, 'min_fps': 1,
                            'max_fps': 240, 'min_deadline_ms': 1, 'max_deadline_ms': 60000}}),
    ('welcome_volume', {'type': 'welcome', 'protocol': 1, 'session': 4, 'scene': 'ct_head', 'triangles': 0,
                        'bounds': {'lo': [0, 0, 0], 'hi': [1, 1, 0.5]}, 'width': 1024, 'height': 768,
                        'fps': 20, 'deadline_ms': 50, 'volume': True,
                        'limits': {'max_width': 4096, 'max_height': 4096, 'max_message_bytes': 65536, 'min_fps': 1,
                                   'max_fps': 240, 'min_deadline_ms': 1, 'max_deadline_ms': 60000}}),
    ('stats', {'type': 'stats', 'frames': 300, 'late': 2, 'skipped': 5, 'fps': 29.5,
               'frame_ms': {'p50': 20.5, 'p99': 31.0, 'max': 34.5}, 'traced_share': 0.25, 'bytes': 1234567}),
    ('error', {'type': 'error', 'code': 'unknown_scene', 'close_code': 4040, 'message': "no scene 'x'",
               'fatal': True}),
]

render = [
    ('render_minimal', {'scene': 'bunny'}, {'scene': 'bunny', 'width': 1024, 'height': 768, 'format': 'png'}),
    ('render_deadline_jpeg', {'scene': 'bunny', 'width': 320, 'height': 240, 'deadline_ms': 50, 'format': 'jpeg',
                              'camera': {'orbit': {'azimuth': 10, 'elevation': 5, 'distance': 2}, 'fov': 30},
                              'settings': {'mode': 'pattern', 'shading': 'primary'}},
     {'scene': 'bunny', 'width': 320, 'height': 240, 'deadline_ms': 50, 'format': 'jpeg',
      'camera': {'orbit': {'azimuth': 10, 'elevation': 5, 'distance': 2}, 'fov': 30},
      'settings': {'mode': 'pattern', 'shading': 'primary'}}),
]
render_errors = [
    ('render_no_scene', '{"width": 10}', 'invalid_field'),
    ('render_huge', '{"scene": "bunny", "width": 8192, "height": 8192}', 'limit_exceeded'),
    ('render_bad_format', '{"scene": "bunny", "format": "bmp"}', 'invalid_field'),
    ('render_traversal', '{"scene": "..%2f..%2fetc"}', 'invalid_scene_name'),
]


def text(obj):
    return json.dumps(obj, separators=(',', ':'))


# PROTOCOL.md's "Error codes" table is the one statement of each code's close code, HTTP
# status and whether a retry may cure it; the C++ and JS codecs are tested against it here.
error_codes = []
with open(os.path.join(HERE, '..', 'PROTOCOL.md')) as f:
    for line in f:
        m = re.match(r'^\| `(\w+)` \| (\d+) \| (\d+) \| (yes|no) \|', line)
        if m:
            error_codes.append({'name': m.group(1), 'close_code': int(m.group(2)), 'http_status': int(m.group(3)),
                                'retry': m.group(4) == 'yes'})
assert len(error_codes) >= 20, 'PROTOCOL.md error table not found'

doc = {
    'protocol': 1,
    'note': 'Generated by generate.py; see PROTOCOL.md. Expected parses compare as JSON values.',
    'frames': frames,
    'invalid_frames': invalid_frames,
    'client_messages': [{'name': n, 'text': text(t), 'expect': e} for n, t, e in client],
    'client_errors': [{'name': n, 'text': t, 'error': e} for n, t, e in client_errors],
    'server_messages': [{'name': n, 'text': text(t), 'expect': t} for n, t in server],
    'render_requests': [{'name': n, 'text': text(t), 'expect': e} for n, t, e in render],
    'render_errors': [{'name': n, 'text': t, 'error': e} for n, t, e in render_errors],
    'oversized_message': {'limit': 65536, 'error': 'message_too_large',
                          'note': 'a hello padded with spaces to limit + 1 bytes'},
    'error_codes': error_codes,
}
with open(os.path.join(HERE, 'vectors.json'), 'w') as f:
    json.dump(doc, f, indent=1)
    f.write('\n')
