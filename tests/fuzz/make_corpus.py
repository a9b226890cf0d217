#!/usr/bin/env python3
"""Writes the seed corpora of the fuzzers (tests/fuzz/corpus/TARGET/) from the project's
own inputs: the protocol's golden vectors (protocol/vectors) and tiny procedural scene files
made here. Nothing is read from shared/ or downloaded. The .vdb seeds come from
fuzz_make_vdb_seeds, built in the fuzz build (pass its path, or they are left as they are).
Files named regress-* (minimised crash inputs) are never touched.

    cmake --build build-fuzz --target fuzz_make_vdb_seeds   # after scripts/fuzz.sh configured it
    python3 tests/fuzz/make_corpus.py [build-fuzz/bin/fuzz_make_vdb_seeds]
"""
import base64
import json
import os
import struct
import subprocess
import sys
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
VECTORS = os.path.join(ROOT, "protocol", "vectors")
CORPUS = os.path.join(HERE, "corpus")


def put(target, name, data):
    folder = os.path.join(CORPUS, target)
    os.makedirs(folder, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


# --- protocol ------------------------------------------------------------------------
def protocol_seeds():
    with open(os.path.join(VECTORS, "vectors.json")) as f:
        v = json.load(f)
    for group in ("client_messages", "client_errors", "render_requests", "render_errors"):
        for m in v[group]:
            put("client_message", m["name"], m["text"])
    for m in v["server_messages"]:
        put("server_message", m["name"], m["text"])
    for name in sorted(os.listdir(VECTORS)):
        if name.endswith(".bin"):
            with open(os.path.join(VECTORS, name), "rb") as f:
                put("frame_header", name[: -len(".bin")], f.read())
    # The transfer-function fuzzer reads one text as the engine's file format and as the
    # protocol's "transfer_function" value.
    for m in v["client_messages"] + v["client_errors"]:
        if m["name"].startswith("settings_tf"):
            try:
                tf = json.loads(m["text"])["transfer_function"]
            except (ValueError, KeyError):
                continue
            put("transfer_function", "protocol_" + m["name"], json.dumps(tf))
    tf = {
        "engine_preset": {"preset": "ct-soft-tissue"},
        "engine_objects": {"name": "ramp", "points": [
            {"value": 0.0, "color": [0, 0, 0], "opacity": 0.0},
            {"value": 0.5, "color": [1, 0.5, 0.25], "opacity": 0.1},
            {"value": 1.0, "opacity": 1.0}]},
        "engine_arrays": {"points": [[0.0, 0, 0, 0, 0], [0.25, 1, 1, 1, 0.5], [1.0, 1, 1, 1, 1]]},
        "engine_one_point": {"points": [[0.5, 0.2, 0.4, 0.6, 0.8]]},
        "protocol_preset_name": "ct-skin",
    }
    for name, value in tf.items():
        put("transfer_function", name, json.dumps(value))


# --- meshes --------------------------------------------------------------------------
TETRA_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
CUBE_V = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
CUBE_Q = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def ply_seeds():
    def header(fmt, nv, nf, extra_vertex=(), face="list uchar int vertex_indices"):
        lines = ["ply", "format %s 1.0" % fmt, "comment hardline fuzz seed", "element vertex %d" % nv,
                 "property float x", "property float y", "property float z"]
        lines += ["property %s" % p for p in extra_vertex]
        lines += ["element face %d" % nf, "property " + face, "end_header"]
        return "\n".join(lines) + "\n"

    body = "".join("%g %g %g\n" % v for v in TETRA_V) + "".join("3 %d %d %d\n" % f for f in TETRA_F)
    put("ply", "tetra_ascii.ply", header("ascii", 4, 4) + body)
    body = "".join("%g %g %g %g %g %g\n" % (v + v) for v in CUBE_V) + "".join("4 %d %d %d %d\n" % q for q in CUBE_Q)
    put("ply", "cube_quads_normals.ply", header("ascii", 8, 6, ("float nx", "float ny", "float nz")) + body)
    body = "".join("%g %g %g 200 100 50\n" % v for v in TETRA_V) + "".join("3 %d %d %d\n" % f for f in TETRA_F)
    put("ply", "tetra_colors.ply",
        header("ascii", 4, 4, ("uchar red", "uchar green", "uchar blue")) + body)
    for fmt, end in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
        b = header(fmt, 4, 4).encode()
        b += b"".join(struct.pack(end + "3f", *v) for v in TETRA_V)
        b += b"".join(struct.pack(end + "B3i", 3, *f) for f in TETRA_F)
        put("ply", "tetra_%s.ply" % fmt, b)


def obj_seeds():
    v = "".join("v %g %g %g\n" % p for p in TETRA_V)
    put("obj", "tetra.obj", "# hardline fuzz seed\n" + v + "".join("f %d %d %d\n" % tuple(i + 1 for i in f) for f in TETRA_F))
    vn = "".join("vn %g %g %g\n" % p for p in TETRA_V)
    vt = "vt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\n"
    faces = "".join("f %s\n" % " ".join("%d/%d/%d" % (i + 1, i + 1, i + 1) for i in f) for f in TETRA_F)
    put("obj", "tetra_uv_normals.obj", "o tetra\n" + v + vt + vn + "usemtl none\ns 1\n" + faces)
    faces = "".join("f %s\n" % " ".join(str(i - 8) for i in q) for q in CUBE_Q)  # negative indices
    put("obj", "cube_quads_negative.obj", "g cube\n" + "".join("v %g %g %g\n" % p for p in CUBE_V) + faces)
    put("obj", "tetra_vn_only.obj", v + vn + "".join("f %s\n" % " ".join("%d//%d" % (i + 1, i + 1) for i in f) for f in TETRA_F))


def off_seeds():
    body = "".join("%g %g %g\n" % p for p in TETRA_V) + "".join("3 %d %d %d\n" % f for f in TETRA_F)
    put("off", "tetra.off", "OFF\n4 4 6\n" + body)
    body = "".join("%g %g %g\n" % p for p in CUBE_V) + "".join("4 %d %d %d %d\n" % q for q in CUBE_Q)
    put("off", "cube_quads.off", "OFF\n8 6 12\n" + body)
    # A comment line (the loader refuses it today: a SceneError, as any refusal).
    put("off", "cube_quads_comment.off", "OFF\n# hardline fuzz seed\n8 6 12\n" + body)
    body = "".join("%g %g %g 0.5 0.25 1 1\n" % p for p in TETRA_V) + "".join("3 %d %d %d\n" % f for f in TETRA_F)
    put("off", "tetra_colors.off", "COFF\n4 4 6\n" + body)
    body = "".join("%g %g %g %g %g %g\n" % (p + p) for p in TETRA_V) + "".join("3 %d %d %d\n" % f for f in TETRA_F)
    put("off", "tetra_normals.off", "NOFF\n4 4 6\n" + body)


def tri_normal(a, b, c):
    u = [b[i] - a[i] for i in range(3)]
    w = [c[i] - a[i] for i in range(3)]
    return (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])


def stl_seeds():
    tris = [[TETRA_V[i] for i in f] for f in TETRA_F]
    s = "solid tetra\n"
    for t in tris:
        s += " facet normal %g %g %g\n  outer loop\n" % tri_normal(*t)
        s += "".join("   vertex %g %g %g\n" % p for p in t)
        s += "  endloop\n endfacet\n"
    put("stl", "tetra_ascii.stl", s + "endsolid tetra\n")
    b = b"hardline fuzz seed".ljust(80, b" ") + struct.pack("<I", len(tris))
    for t in tris:
        b += struct.pack("<3f", *tri_normal(*t)) + b"".join(struct.pack("<3f", *p) for p in t) + b"\0\0"
    put("stl", "tetra_binary.stl", b)
    # A binary file whose 80-byte header starts with "solid" (legal, and a known trap).
    put("stl", "tetra_binary_solid_header.stl", b"solid" + b[5:])


# --- glTF ----------------------------------------------------------------------------
def png_2x2():
    raw = b"".join(b"\0" + bytes(row) for row in ([255, 0, 0, 0, 255, 0], [0, 0, 255, 255, 255, 255]))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def gltf_doc(index_type, with_texture, with_normals, node_extra=None):
    """A tetrahedron as one glTF document and its binary buffer."""
    buf = b"".join(struct.pack("<3f", *p) for p in TETRA_V)
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": len(buf), "target": 34962}]
    accessors = [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                  "min": [0, 0, 0], "max": [1, 1, 1]}]
    attributes = {"POSITION": 0}
    if with_normals:
        off = len(buf)
        buf += b"".join(struct.pack("<3f", *[c / 3 ** 0.5 for c in (1, 1, 1)]) for _ in TETRA_V)
        views.append({"buffer": 0, "byteOffset": off, "byteLength": 48, "target": 34962})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": 4, "type": "VEC3"})
        attributes["NORMAL"] = len(accessors) - 1
    if with_texture:
        off = len(buf)
        buf += b"".join(struct.pack("<2f", p[0], p[1]) for p in TETRA_V)
        views.append({"buffer": 0, "byteOffset": off, "byteLength": 32, "target": 34962})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": 4, "type": "VEC2"})
        attributes["TEXCOORD_0"] = len(accessors) - 1
    fmt, ctype = {"u16": ("<H", 5123), "u32": ("<I", 5125), "u8": ("<B", 5121)}[index_type]
    while len(buf) % 4:
        buf += b"\0"
    off = len(buf)
    idx = b"".join(struct.pack(fmt, i) for f in TETRA_F for i in f)
    buf += idx
    views.append({"buffer": 0, "byteOffset": off, "byteLength": len(idx), "target": 34963})
    accessors.append({"bufferView": len(views) - 1, "componentType": ctype, "count": 12, "type": "SCALAR"})
    material = {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0]}}
    doc = {"asset": {"version": "2.0", "generator": "hardline fuzz seed"},
           "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [dict({"mesh": 0}, **(node_extra or {}))],
           "meshes": [{"primitives": [{"attributes": attributes, "indices": len(accessors) - 1,
                                       "material": 0, "mode": 4}]}],
           "materials": [material], "accessors": accessors, "bufferViews": views}
    if with_texture:
        png = png_2x2()
        while len(buf) % 4:
            buf += b"\0"
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(png)})
        buf += png
        doc["images"] = [{"bufferView": len(views) - 1, "mimeType": "image/png"}]
        doc["textures"] = [{"source": 0, "sampler": 0}]
        doc["samplers"] = [{"magFilter": 9729, "minFilter": 9729}]
        material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    return doc, buf


def glb(doc, buf):
    doc = dict(doc, buffers=[{"byteLength": len(buf)}])
    j = json.dumps(doc, separators=(",", ":")).encode()
    j += b" " * (-len(j) % 4)
    buf += b"\0" * (-len(buf) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j + struct.pack("<II", len(buf), 0x004E4942) + buf
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def gltf_embedded(doc, buf):
    uri = "data:application/octet-stream;base64," + base64.b64encode(buf).decode()
    return json.dumps(dict(doc, buffers=[{"byteLength": len(buf), "uri": uri}]), indent=1)


def gltf_seeds():
    variants = {
        "tetra_u16": ("u16", False, False, None),
        "tetra_u32_normals": ("u32", False, True, {"translation": [1, 2, 3], "scale": [2, 2, 2]}),
        "tetra_u8_texture": ("u8", True, False, {"rotation": [0, 0.7071068, 0, 0.7071068]}),
        "tetra_matrix": ("u16", False, False, {"matrix": [2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 1, 1, 1, 1]}),
    }
    for name, (it, tex, nrm, node) in variants.items():
        doc, buf = gltf_doc(it, tex, nrm, node)
        put("glb", name + ".glb", glb(doc, buf))
        put("gltf", name + ".gltf", gltf_embedded(doc, buf))
    # Glass (KHR_materials_transmission / ior), as the README lists.
    doc, buf = gltf_doc("u16", False, False)
    doc["extensionsUsed"] = ["KHR_materials_transmission", "KHR_materials_ior"]
    doc["materials"][0]["extensions"] = {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                                         "KHR_materials_ior": {"ior": 1.5}}
    put("glb", "tetra_glass.glb", glb(doc, buf))
    put("gltf", "tetra_glass.gltf", gltf_embedded(doc, buf))
    # A node tree: a parent transform over two children sharing the mesh.
    doc, buf = gltf_doc("u16", False, False)
    doc["nodes"] = [{"children": [1, 2], "translation": [0, 1, 0]}, {"mesh": 0}, {"mesh": 0, "scale": [0.5, 0.5, 0.5]}]
    put("glb", "tetra_tree.glb", glb(doc, buf))
    put("gltf", "tetra_tree.gltf", gltf_embedded(doc, buf))


def vdb_seeds(helper):
    folder = os.path.join(CORPUS, "vdb")
    os.makedirs(folder, exist_ok=True)
    subprocess.run([helper, folder], check=True, env=dict(os.environ, ASAN_OPTIONS="detect_leaks=0"))


def main():
    protocol_seeds()
    ply_seeds()
    obj_seeds()
    off_seeds()
    stl_seeds()
    gltf_seeds()
    if len(sys.argv) > 1:
        vdb_seeds(sys.argv[1])
    else:
        print("make_corpus: no fuzz_make_vdb_seeds given, the .vdb seeds are left as they are")
    for target in sorted(os.listdir(CORPUS)):
        files = os.listdir(os.path.join(CORPUS, target))
        print("%-18s %3d files, %6d bytes" % (target, len(files),
                                             sum(os.path.getsize(os.path.join(CORPUS, target, f)) for f in files)))


if __name__ == "__main__":
    main()
