#!/usr/bin/env python3
"""An independent evaluation of a relic retroanimation (glTF 2.0 / GLB), with NumPy only.

It reads the GLB's accessors (dense, sparse, normalised integers), samples the animation at a
time (LINEAR: lerp for translation, scale and morph weights, slerp for rotation), composes node
transforms from the scene roots, applies morph targets and skinning as the glTF 2.0 specification
says (the skinned mesh node's own transform is ignored), and maps glTF metres, Y up back to
relic's millimetres, Z up by the documented convention: relic (x, y, z) = 1000 (x, -z, y).

Usage: gltf_skin.py FILE.glb TIME=EXPORT.ply [TIME=EXPORT.ply ...]

For each pair it compares the evaluated mesh with the PLY that `relic export` wrote:
  * the first primitive's vertices, index by index, when the counts agree;
  * the number of triangles of non-zero area (over all primitives) with the PLY's triangles;
  * each corner of a non-degenerate triangle of a later primitive against the PLY's vertices.
It prints one JSON line per pair and exits 1 when any error exceeds 1e-5 x the largest
coordinate of the PLY.
"""

import json
import struct
import sys

import numpy as np

COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
NORM = {np.uint8: 255.0, np.uint16: 65535.0}


def read_glb(path):
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data), "not a GLB 2.0 file"
    off, doc, binary = 12, None, b""
    while off < len(data):
        clen, ctype = struct.unpack_from("<I4s", data, off)
        chunk = data[off + 8 : off + 8 + clen]
        if ctype == b"JSON":
            doc = json.loads(chunk)
        elif ctype == b"BIN\x00":
            binary = chunk
        off += 8 + clen
    return doc, binary


def view_bytes(doc, binary, index, offset, nbytes):
    view = doc["bufferViews"][index]
    start = view.get("byteOffset", 0) + offset
    assert "byteStride" not in view, "interleaved views are not used by relic"
    return binary[start : start + nbytes]


def accessor(doc, binary, index):
    acc = doc["accessors"][index]
    dtype = COMPONENTS[acc["componentType"]]
    width = WIDTH[acc["type"]]
    count = acc["count"]
    if "bufferView" in acc:
        nbytes = count * width * np.dtype(dtype).itemsize
        raw = view_bytes(doc, binary, acc["bufferView"], acc.get("byteOffset", 0), nbytes)
        values = np.frombuffer(raw, dtype=dtype).reshape(count, width).astype(np.float64 if dtype == np.float32 else np.int64)
    else:
        values = np.zeros((count, width), dtype=np.float64 if dtype == np.float32 else np.int64)
    sparse = acc.get("sparse")
    if sparse:
        n = sparse["count"]
        idt = COMPONENTS[sparse["indices"]["componentType"]]
        iraw = view_bytes(doc, binary, sparse["indices"]["bufferView"], sparse["indices"].get("byteOffset", 0), n * np.dtype(idt).itemsize)
        idx = np.frombuffer(iraw, dtype=idt).astype(np.int64)
        vraw = view_bytes(doc, binary, sparse["values"]["bufferView"], sparse["values"].get("byteOffset", 0), n * width * np.dtype(dtype).itemsize)
        values = values.copy()
        values[idx] = np.frombuffer(vraw, dtype=dtype).reshape(n, width)
    if acc.get("normalized"):
        values = values / NORM[dtype]
    return values


def quat_matrix(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def slerp(a, b, u):
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + u * (b - a)
    else:
        th = np.arccos(d)
        q = (np.sin((1 - u) * th) * a + np.sin(u * th) * b) / np.sin(th)
    return q / np.linalg.norm(q)


def sample(times, values, t, path):
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    i = int(np.searchsorted(times, t, side="right")) - 1
    u = (t - times[i]) / (times[i + 1] - times[i])
    if path == "rotation":
        return slerp(values[i], values[i + 1], u)
    return values[i] + u * (values[i + 1] - values[i])


def evaluate(doc, binary, t):
    nodes = doc["nodes"]
    trs = []
    for n in nodes:
        assert "matrix" not in n, "relic writes TRS nodes"
        trs.append(
            {
                "translation": np.array(n.get("translation", [0, 0, 0]), dtype=np.float64),
                "rotation": np.array(n.get("rotation", [0, 0, 0, 1]), dtype=np.float64),
                "scale": np.array(n.get("scale", [1, 1, 1]), dtype=np.float64),
            }
        )
    morph = {i: np.array(doc["meshes"][n["mesh"]].get("weights", []), dtype=np.float64) for i, n in enumerate(nodes) if "mesh" in n}
    for anim in doc.get("animations", [])[:1]:
        for ch in anim["channels"]:
            s = anim["samplers"][ch["sampler"]]
            assert s.get("interpolation", "LINEAR") == "LINEAR"
            times = accessor(doc, binary, s["input"])[:, 0]
            out = accessor(doc, binary, s["output"])
            node, path = ch["target"]["node"], ch["target"]["path"]
            if path == "weights":
                nt = len(morph[node])
                v = sample(times, out.reshape(len(times), nt), t, path)
                morph[node] = v
            else:
                trs[node][path] = sample(times, out, t, path)
    local = []
    for p in trs:
        m = np.eye(4)
        m[:3, :3] = quat_matrix(p["rotation"]) * p["scale"][None, :]
        m[:3, 3] = p["translation"]
        local.append(m)
    world = [None] * len(nodes)

    def visit(i, parent):
        world[i] = parent @ local[i]
        for c in nodes[i].get("children", []):
            visit(c, world[i])

    for r in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(r, np.eye(4))
    prims = []
    for i, n in enumerate(nodes):
        if "mesh" not in n:
            continue
        mesh = doc["meshes"][n["mesh"]]
        skin = doc["skins"][n["skin"]] if "skin" in n else None
        if skin:
            ibm = accessor(doc, binary, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
            joints = np.array([world[j] @ ibm[k] for k, j in enumerate(skin["joints"])])
        for prim in mesh["primitives"]:
            a = prim["attributes"]
            pos = accessor(doc, binary, a["POSITION"]).copy()
            for w, target in zip(morph.get(i, []), prim.get("targets", [])):
                if w != 0:
                    pos += w * accessor(doc, binary, target["POSITION"])
            hom = np.c_[pos, np.ones(len(pos))]
            if skin:
                out = np.zeros((len(pos), 4))
                s = 0
                while "JOINTS_%d" % s in a:
                    jj = accessor(doc, binary, a["JOINTS_%d" % s])
                    ww = accessor(doc, binary, a["WEIGHTS_%d" % s])
                    for c in range(4):
                        m = joints[jj[:, c]]
                        out += ww[:, c : c + 1] * np.einsum("vij,vj->vi", m, hom)
                    s += 1
            else:
                out = hom @ world[i].T
            xyz = out[:, :3]
            relic = 1000.0 * np.c_[xyz[:, 0], -xyz[:, 2], xyz[:, 1]]
            tris = accessor(doc, binary, prim["indices"]).reshape(-1, 3)
            prims.append((relic, tris))
    return prims


def read_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in header, "relic exports binary little-endian PLY"
    nv = nf = 0
    props = []
    elem = None
    for line in header:
        w = line.split()
        if w[:1] == ["element"]:
            elem = w[1]
            if elem == "vertex":
                nv = int(w[2])
            elif elem == "face":
                nf = int(w[2])
        elif w[:1] == ["property"] and elem == "vertex":
            props.append(w[1])
    size = {"float": 4, "uchar": 1, "double": 8}
    vdt = np.dtype([(f"p{i}", {"float": "<f4", "uchar": "u1", "double": "<f8"}[t]) for i, t in enumerate(props)])
    verts = np.frombuffer(data, dtype=vdt, count=nv, offset=end)
    xyz = np.c_[verts["p0"], verts["p1"], verts["p2"]].astype(np.float64)
    fdt = np.dtype([("n", "u1"), ("i", "<u4", (3,))])
    faces = np.frombuffer(data, dtype=fdt, count=nf, offset=end + nv * sum(size[t] for t in props))
    assert (faces["n"] == 3).all()
    return xyz, faces["i"].astype(np.int64)


def area2(p, t):
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return np.linalg.norm(np.cross(b - a, c - a), axis=1)


def check(doc, binary, t, ply):
    xyz, faces = read_ply(ply)
    largest = max(1.0, float(np.abs(xyz).max()))
    tol = 1e-5 * largest
    prims = evaluate(doc, binary, t)
    p0, _ = prims[0]
    result = {"time": t, "ply": ply, "largest": largest, "tolerance": tol}
    if len(p0) == len(xyz):
        result["max_vertex_error"] = float(np.abs(p0 - xyz).max())
    else:
        result["max_vertex_error"] = None
        result["note"] = "vertex counts differ (%d glTF, %d PLY): compared by nearest vertex" % (len(p0), len(xyz))
    shown = 0
    corner_err = 0.0
    for k, (p, tris) in enumerate(prims):
        keep = area2(p, tris) > tol * tol
        shown += int(keep.sum())
        if (k > 0 or result["max_vertex_error"] is None) and keep.any():
            corners = p[tris[keep].ravel()]
            for block in np.array_split(corners, max(1, len(corners) // 256)):
                d = np.sqrt(((block[:, None, :] - xyz[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
                corner_err = max(corner_err, float(d.max()))
    result["shown_triangles"] = shown
    result["ply_triangles"] = len(faces)
    result["max_corner_error"] = corner_err
    ok = shown == len(faces) and corner_err <= tol
    if result["max_vertex_error"] is not None:
        ok = ok and result["max_vertex_error"] <= tol
    result["ok"] = bool(ok)
    return result


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    doc, binary = read_glb(argv[1])
    bad = 0
    for pair in argv[2:]:
        t, ply = pair.split("=", 1)
        r = check(doc, binary, float(t), ply)
        print(json.dumps(r))
        bad += not r["ok"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
