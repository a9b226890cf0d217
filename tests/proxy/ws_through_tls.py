#!/usr/bin/env python3
"""One WebSocket session through the TLS proxy (standard library only): the upgrade with a
browser's Origin, hello with the token, then the welcome and one frame. Exit 0 on success.
usage: ws_through_tls.py PORT HOST ORIGIN TOKEN EXPECT_STATUS"""
import base64, json, os, socket, ssl, struct, sys

port, host, origin, token, expect = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
ctx = ssl.create_default_context()
ctx.check_hostname = False
ctx.verify_mode = ssl.CERT_NONE  # the test's own self-signed certificate
s = ctx.wrap_socket(socket.create_connection(("127.0.0.1", port), timeout=20), server_hostname=host)
key = base64.b64encode(os.urandom(16)).decode()
s.sendall((f"GET /api/stream HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
           f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nOrigin: {origin}\r\n\r\n").encode())
head = b""
while b"\r\n\r\n" not in head:
    chunk = s.recv(4096)
    if not chunk:
        break
    head += chunk
status = int(head.split(b" ", 2)[1]) if head else 0
if status != expect:
    sys.exit(f"upgrade answered {status}, expected {expect}: {head[:200]!r}")
if expect != 101:
    sys.exit(0)
buf = head.split(b"\r\n\r\n", 1)[1]

def send_text(text):
    data, mask = text.encode(), os.urandom(4)
    n = len(data)
    header = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
    s.sendall(header + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

def read_exact(n):
    global buf
    while len(buf) < n:
        chunk = s.recv(65536)
        if not chunk:
            sys.exit("the connection closed")
        buf += chunk
    out, buf = buf[:n], buf[n:]
    return out

def read_message():
    b0, b1 = read_exact(2)
    n = b1 & 0x7F
    if n == 126:
        n = struct.unpack(">H", read_exact(2))[0]
    elif n == 127:
        n = struct.unpack(">Q", read_exact(8))[0]
    return b0 & 0x0F, read_exact(n)

send_text(json.dumps({"type": "hello", "protocol": 1, "scene": "builtin:default", "width": 64, "height": 48,
                      "fps": 10, "token": token, "settings": {"shading": "primary"}}))
opcode, data = read_message()
if opcode != 1 or json.loads(data).get("type") != "welcome":
    sys.exit(f"expected a welcome, got opcode {opcode}: {data[:200]!r}")
opcode, data = read_message()
if opcode != 2 or len(data) < 16:
    sys.exit(f"expected a binary frame, got opcode {opcode} of {len(data)} bytes")
print("websocket through the proxy: welcome and a frame of", len(data), "bytes")
