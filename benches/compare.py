#!/usr/bin/env python3
"""relic side by side with its peers, on the same generated data, in interleaved rounds.

    bash benches/compare.sh [--vertices N] [--rounds R] [--venv DIR] [--python PY]
                            [--blender PATH] [--bpy-python PY] [--keep DIR]

The data is `relic demo --vertices N` (a fragmented rib and its restoration history; N from 500 to
20,000,000, default 100,000; R rounds, default 5); the STL and
PLY files the peers read are `relic export`s of its steps. Every round runs relic, then each peer,
task by task, so that a slow phase of the machine hits both sides. The timed peers (trimesh,
NumPy, pymeshlab, point-cloud-utils, fcpw, Blender and the bpy module) run in long-lived worker
processes and are timed inside them, so their interpreter start and imports are not counted; relic
is timed as a whole process (its start, reading the store and writing the output included), which
favours the peers. zstd and git are not timed: they only give the store-size comparison (zstd -19
of each step's STL, and a git repository of one STL per step, beside relic's growth per step).

RELIC=path/to/relic uses that binary; otherwise, once the arguments are checked (a bad one is exit
2 before anything runs), `cargo build --release --locked` builds one. The scratch folder (and the
temporary folders of Blender and bpy, kept inside it) is removed however the run ends, SIGTERM and
SIGHUP included; the worker processes are ended with it.

Nothing is installed unless asked: a missing peer skips its rows with a note on how to install it.
`--venv DIR` uses DIR's Python for the Python peers and, only when DIR does not exist yet, creates
it there and installs trimesh numpy pymeshlab point-cloud-utils fcpw into it.

This file is also the worker: `python3 compare.py --worker` (or inside Blender, after `--`) reads
one JSON request per line on stdin and answers one `RELIC-BENCH {json}` line per request.
"""

import atexit
import json
import os
import platform
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

PY_PEERS = "trimesh numpy pymeshlab point-cloud-utils fcpw"
INSTALL = f"python3 -m venv V && V/bin/pip install {PY_PEERS}   (then --venv V)"
TAG = "RELIC-BENCH "
REL_TOL = 1e-6

# ----------------------------------------------------------------------------------------------
# The worker: runs inside the peers' Python or inside Blender.
# ----------------------------------------------------------------------------------------------


def _read_obj_vertices_faces(path):
    verts, faces = [], []
    with open(path, encoding="ascii") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append(tuple(float(x) for x in line.split()[1:4]))
            elif line.startswith("f "):
                faces.append(tuple(int(x.split("/")[0]) - 1 for x in line.split()[1:]))
    return verts, faces


class Worker:
    def __init__(self):
        self.state = {}

    # -- what this interpreter has
    def probe(self, _req):
        have = {"python": platform.python_version()}
        for mod, name in (("trimesh", "trimesh"), ("numpy", "numpy"), ("pymeshlab", "pymeshlab"),
                          ("point_cloud_utils", "point-cloud-utils"), ("fcpw", "fcpw"),
                          ("bpy", "bpy")):
            try:
                m = __import__(mod)
            except Exception:  # noqa: BLE001 - any failure means "not usable"
                continue
            v = getattr(m, "__version__", None)
            if mod == "bpy":
                v = m.app.version_string
            elif mod == "pymeshlab":
                try:
                    from importlib.metadata import version
                    v = version("pymeshlab")
                except Exception:  # noqa: BLE001
                    v = v or "?"
            elif v is None:
                try:
                    from importlib.metadata import version
                    v = version(name)
                except Exception:  # noqa: BLE001
                    v = "?"
            have[name] = v
        return have

    # -- STL import
    def trimesh_load(self, req):
        import trimesh
        t = time.perf_counter()
        m = trimesh.load(req["path"])  # merges duplicate vertices, like relic's welding
        dt = time.perf_counter() - t
        return {"seconds": dt, "vertices": len(m.vertices), "triangles": len(m.faces)}

    def blender_stl_import(self, req):
        import bpy
        if hasattr(bpy.ops.wm, "stl_import") and bpy.app.version >= (3, 6, 0):
            op, how = bpy.ops.wm.stl_import, "bpy.ops.wm.stl_import (C++)"
        else:
            import addon_utils
            addon_utils.enable("io_mesh_stl", default_set=True)
            op, how = bpy.ops.import_mesh.stl, "bpy.ops.import_mesh.stl (Python add-on)"
        before = set(bpy.data.objects)
        t = time.perf_counter()
        op(filepath=req["path"])
        dt = time.perf_counter() - t
        new = [o for o in bpy.data.objects if o not in before]
        nv = sum(len(o.data.vertices) for o in new)
        nt = sum(len(o.data.polygons) for o in new)
        for o in new:
            me = o.data
            bpy.data.objects.remove(o, do_unlink=True)
            bpy.data.meshes.remove(me)
        return {"seconds": dt, "vertices": nv, "triangles": nt, "how": how}

    # -- LBS
    def numpy_lbs(self, req):
        import numpy as np
        key = ("lbs", req["case"])
        if key not in self.state:
            verts = []
            with open(os.path.join(req["case"], "base.obj"), encoding="ascii") as fh:
                for line in fh:
                    if line.startswith("v "):
                        verts.append(line[2:])
            verts = np.array([[float(x) for x in v.split()[:3]] for v in verts], dtype=np.float32)
            weights = json.load(open(os.path.join(req["case"], "weights.json")))
            rng = np.random.default_rng(1)
            groups = []
            for g in sorted(weights["groups"], key=lambda g: g["index"]):
                if not g["weights"]:
                    continue
                a = np.array(g["weights"], dtype=np.float64)
                idx = a[:, 0].astype(np.int64)
                w = a[:, 1].astype(np.float32)
                # The rigid transform of the segment: any rotation and shift costs the same.
                q = rng.normal(size=4)
                q /= np.linalg.norm(q)
                w0, x, y, z = q
                r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w0), 2 * (x * z + y * w0)],
                              [2 * (x * y + z * w0), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w0)],
                              [2 * (x * z - y * w0), 2 * (y * z + x * w0), 1 - 2 * (x * x + y * y)]])
                m = np.eye(4, dtype=np.float32)
                m[:3, :3] = r
                m[:3, 3] = rng.uniform(-2, 2, 3)
                groups.append((idx, w, m))
            self.state[key] = (verts, groups)
        verts, groups = self.state[key]
        t = time.perf_counter()
        out = np.zeros_like(verts)
        total = np.zeros(len(verts), dtype=np.float32)
        for idx, w, m in groups:
            moved = verts[idx] @ m[:3, :3].T + m[:3, 3]
            out[idx] += moved * w[:, None]  # indices are unique within a group
            total[idx] += w
        done = total > 0
        out[done] /= total[done][:, None]
        out[~done] = verts[~done]
        dt = time.perf_counter() - t
        return {"seconds": dt, "vertices": len(verts), "groups": len(groups)}

    def blender_armature(self, req):
        import bpy
        key = ("armature", req["case"])
        if key not in self.state:
            # Build the rig the way the Blender bridge's tests do (tests/blender/build_scene.py).
            src = open(req["build_scene"], encoding="utf-8").read()
            src = src[: src.rstrip().rfind("\nmain()")]
            ns = {"__name__": "build_scene"}
            exec(compile(src, req["build_scene"], "exec"), ns)
            case = req["case"]
            t0 = time.perf_counter()
            rig = json.load(open(os.path.join(case, "rig.json")))
            weights = json.load(open(os.path.join(case, "weights.json")))
            steps = [s for s in json.load(open(os.path.join(case, "steps.json")))["steps"]
                     if s["index"] >= 1]
            verts, faces = _read_obj_vertices_faces(os.path.join(case, "base.obj"))
            me = bpy.data.meshes.new("specimen")
            me.from_pydata(verts, [], faces)
            me.update()
            mesh_ob = bpy.data.objects.new(rig["mesh_object"]["name"], me)
            bpy.context.scene.collection.objects.link(mesh_ob)
            ns["set_xform"](mesh_ob, rig["mesh_object"])
            arm_ob = ns["build_armature"](rig["armature_object"]["name"], rig, steps[0]["pose"])
            for g in sorted(weights["groups"], key=lambda g: g["index"]):
                mesh_ob.vertex_groups.new(name=g["name"])
            for g in sorted(weights["groups"], key=lambda g: g["index"]):
                vg = mesh_ob.vertex_groups[g["index"]]
                by_w = {}
                for (v, w) in g["weights"]:
                    by_w.setdefault(float(w), []).append(v)
                for w, vs in by_w.items():
                    vg.add(vs, w, "REPLACE")
            mod = mesh_ob.modifiers.new("Armature", "ARMATURE")
            mod.object = arm_ob
            mod.use_vertex_groups = True
            mod.use_bone_envelopes = False
            bpy.context.view_layer.update()
            self.state[key] = (ns, arm_ob, mesh_ob, steps, len(verts))
            self.state["build_seconds"] = time.perf_counter() - t0
        ns, arm_ob, mesh_ob, steps, nv = self.state[key]
        # Alternate between the first and the last step so that every request re-evaluates.
        k = self.state.get("flip", 0)
        self.state["flip"] = 1 - k
        ns["set_pose"](arm_ob, steps[-1 if k == 0 else 0]["pose"])
        t = time.perf_counter()
        bpy.context.view_layer.update()  # the depsgraph evaluates the Armature modifier
        dt = time.perf_counter() - t
        ev = mesh_ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        return {"seconds": dt, "vertices": len(ev.data.vertices), "built_in_s": self.state["build_seconds"]}

    # -- surface distance
    def _np_mesh(self, path):
        import trimesh
        import numpy as np
        m = trimesh.load(path, process=False)
        return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int32)

    def pymeshlab_distance(self, req):
        import pymeshlab
        key = ("ml", req["a"], req["b"])
        if key not in self.state:
            ms = pymeshlab.MeshSet()
            ms.load_new_mesh(req["a"])
            ms.load_new_mesh(req["b"])
            self.state[key] = ms
        ms = self.state[key]
        big = pymeshlab.PureValue(1e30)  # count every sample, however far (the default stops at 5 %)
        res = []
        t = time.perf_counter()
        for s, tg in ((0, 1), (1, 0)):
            n = ms.mesh(s).vertex_number()
            res.append(ms.get_hausdorff_distance(sampledmesh=s, targetmesh=tg, savesample=False,
                                                 samplevert=True, sampleedge=False,
                                                 samplefauxedge=False, sampleface=False,
                                                 samplenum=n, maxdist=big))
        dt = time.perf_counter() - t
        h = max(r["max"] for r in res)
        mean = (res[0]["mean"] + res[1]["mean"]) / 2.0
        return {"seconds": dt, "hausdorff": h, "mean": mean,
                "samples": [r["n_samples"] for r in res]}

    def pcu_distance(self, req):
        import numpy as np
        import point_cloud_utils as pcu
        key = ("pcu", req["a"], req["b"])
        if key not in self.state:
            self.state[key] = (self._np_mesh(req["a"]), self._np_mesh(req["b"]))
        (va, fa), (vb, fb) = self.state[key]
        t = time.perf_counter()
        one = []
        for p, (v, f) in ((va, (vb, fb)), (vb, (va, fa))):
            d, fi, bc = pcu.closest_points_on_mesh(p, v, f)
            one.append(np.asarray(d, dtype=np.float64))
        dt = time.perf_counter() - t
        return {"seconds": dt, "hausdorff": float(max(one[0].max(), one[1].max())),
                "mean": float((one[0].mean() + one[1].mean()) / 2.0)}

    def fcpw_distance(self, req):
        # fcpw: a vectorized BVH of closest-point queries, in f32. Each direction builds its
        # target's tree (surface-area heuristic, vectorized, as fcpw recommends) and queries all
        # the other mesh's vertices with an unbounded radius, as relic diff does.
        import numpy as np
        import fcpw
        key = ("fcpw", req["a"], req["b"])
        if key not in self.state:
            self.state[key] = tuple(
                (np.asfortranarray(v, dtype=np.float32), np.asfortranarray(f, dtype=np.int32))
                for v, f in (self._np_mesh(req["a"]), self._np_mesh(req["b"])))
        (va, fa), (vb, fb) = self.state[key]
        t = time.perf_counter()
        one = []
        for p, (v, f) in ((va, (vb, fb)), (vb, (va, fa))):
            scene = fcpw.scene_3D()
            scene.set_object_count(1)
            scene.set_object_vertices(v, 0)
            scene.set_object_triangles(f, 0)
            scene.build(fcpw.aggregate_type.bvh_surface_area, True)
            hits = fcpw.interaction_3D_list()
            scene.find_closest_points(p, np.full(len(p), np.inf, dtype=np.float32), hits)
            one.append(hits)
        dt = time.perf_counter() - t
        one = [np.fromiter((h.d for h in hits), dtype=np.float64, count=len(hits)) for hits in one]
        return {"seconds": dt, "hausdorff": float(max(one[0].max(), one[1].max())),
                "mean": float((one[0].mean() + one[1].mean()) / 2.0)}

    def serve(self):
        for line in sys.stdin:
            line = line.strip()
            if not line:
                continue
            req = json.loads(line)
            try:
                out = getattr(self, req["task"])(req)
                out["ok"] = True
            except Exception as e:  # noqa: BLE001 - reported to the driver, which notes it
                out = {"ok": False, "error": f"{type(e).__name__}: {e}"}
            sys.stdout.write(TAG + json.dumps(out) + "\n")
            sys.stdout.flush()


# ----------------------------------------------------------------------------------------------
# The driver.
# ----------------------------------------------------------------------------------------------


# What a run leaves while it goes: the live workers and the scratch folders. cleanup() ends the
# one and removes the other, at exit and on SIGTERM / SIGHUP (which raise SystemExit, so that it
# runs through atexit like any other ending).
LIVE_PEERS = []
SCRATCH = []


def cleanup():
    # A second signal during the cleanup must not cut it short.
    for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(sig, signal.SIG_IGN)
    while LIVE_PEERS:
        LIVE_PEERS.pop().close(grace=2)
    while SCRATCH:
        shutil.rmtree(SCRATCH.pop(), ignore_errors=True)


def on_signal(signum, _frame):
    raise SystemExit(128 + signum)


class Peer:
    """A long-lived worker process (a Python, or Blender in the background)."""

    def __init__(self, name, argv, tmpdir):
        self.name = name
        # Its temporary files (Blender's and bpy's blender_* folder) go inside the run's scratch
        # folder, so that they are removed with it even when the worker is killed.
        env = dict(os.environ, TMPDIR=tmpdir, TMP=tmpdir, TEMP=tmpdir)
        self.proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, bufsize=1, env=env)
        LIVE_PEERS.append(self)

    def ask(self, **req):
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        for line in self.proc.stdout:
            if line.startswith(TAG):
                return json.loads(line[len(TAG):])
        return {"ok": False, "error": f"{self.name} ended"}

    def close(self, grace=60):
        """End the worker: stdin closed (it returns and exits as usual), then SIGTERM, then
        SIGKILL, each after a wait."""
        if self in LIVE_PEERS:
            LIVE_PEERS.remove(self)
        try:
            self.proc.stdin.close()
        except Exception:  # noqa: BLE001 - it may be gone already
            pass
        for step in (None, self.proc.terminate, self.proc.kill):
            if step:
                try:
                    step()
                except OSError:
                    pass
            try:
                self.proc.wait(timeout=grace if step is None else 5)
                return
            except subprocess.TimeoutExpired:
                continue


def run(argv, cwd=None, capture=True):
    r = subprocess.run(argv, cwd=cwd, stdout=subprocess.PIPE if capture else subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"compare: {' '.join(map(str, argv))} failed ({r.returncode}):\n{r.stderr}")
    return r.stdout


def timed(argv, cwd=None):
    t = time.perf_counter()
    run(argv, cwd=cwd, capture=False)
    return time.perf_counter() - t


def peak_kib(argv, cwd=None):
    r = subprocess.run(["/usr/bin/time", "-v"] + argv, cwd=cwd, stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"compare: {' '.join(map(str, argv))} failed ({r.returncode}):\n{r.stderr}")
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr)
    return int(m.group(1))


def du(path):
    total = 0
    for root, _dirs, files in os.walk(path):
        for f in files:
            total += os.lstat(os.path.join(root, f)).st_size
    return total


def joined(*parts):
    """Words joined by one space, the empty ones (an unknown version) left out."""
    return " ".join(str(p) for p in parts if p)


def within_noise(xs, difference):
    """Whether relic's figure gives no ratio: its median is not above 0, or, for a difference of
    two whole-process times, its min–max range reaches 0 or is wider than the median."""
    med = statistics.median(xs)
    if med <= 0:
        return True
    return difference and (min(xs) <= 0 or max(xs) - min(xs) > med)


def fmt_s(xs):
    if not xs:
        return "-"
    med = statistics.median(xs)

    def f(x):
        return f"{x * 1e3:.1f}" if med < 1.0 else f"{x:.3f}"
    unit = "ms" if med < 1.0 else "s"
    return f"{f(med)} {unit} ({f(min(xs))}–{f(max(xs))})"


def machine():
    model = "?"
    try:
        for line in open("/proc/cpuinfo", encoding="utf-8"):
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    osname = platform.platform()
    try:
        for line in open("/etc/os-release", encoding="utf-8"):
            if line.startswith("PRETTY_NAME="):
                osname = line.split("=", 1)[1].strip().strip('"') + f", Linux {platform.release()}"
    except OSError:
        pass
    mem = "?"
    try:
        for line in open("/proc/meminfo", encoding="utf-8"):
            if line.startswith("MemTotal:"):
                mem = f"{int(line.split()[1]) / 1048576:.0f} GiB"
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {model}, {mem} RAM, {osname}"


def first_line(argv):
    try:
        r = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
        for line in r.stdout.splitlines():
            if line.strip():
                return line.strip()
    except (OSError, subprocess.TimeoutExpired):
        pass
    return None


def usage(message):
    """A bad argument: the message and exit 2, before anything is run or written."""
    print(f"compare: {message}", file=sys.stderr)
    sys.exit(2)


def parse_args(argv):
    opts = {"vertices": 100_000, "rounds": 5, "venv": None, "python": None, "keep": None,
            "blender": None, "bpy_python": None}
    it = iter(argv)
    for a in it:
        if a in ("-h", "--help"):
            print(__doc__)
            sys.exit(0)
        key = a.lstrip("-").replace("-", "_")
        if not a.startswith("--") or key not in opts:
            usage(f"unknown argument {a!r} (see --help)")
        try:
            opts[key] = next(it)
        except StopIteration:
            usage(f"{a} needs a value")
    for k in ("vertices", "rounds"):
        try:
            opts[k] = int(opts[k])
        except ValueError:
            usage(f"--{k} {opts[k]!r} is not a whole number")
    if opts["rounds"] < 1:
        usage("--rounds must be at least 1")
    # relic demo's own range, checked before any peer is started.
    if not 500 <= opts["vertices"] <= 20_000_000:
        usage(f"--vertices {opts['vertices']} is outside 500..=20000000")
    if opts["python"] and opts["venv"]:
        usage("give --python or --venv, not both")
    for k in ("python", "blender", "bpy_python"):
        if opts[k] and not shutil.which(opts[k]):
            usage(f"--{k.replace('_', '-')} {opts[k]}: no such program")
    return opts


def peer_python(opts):
    if opts["python"]:
        return opts["python"]
    if opts["venv"]:
        d = os.path.abspath(opts["venv"])
        py = os.path.join(d, "bin", "python")
        if not os.path.exists(d):
            print(f"creating the venv {d} and installing {PY_PEERS} into it (asked by --venv)", flush=True)
            subprocess.run([sys.executable, "-m", "venv", d], check=True)
            subprocess.run([py, "-m", "pip", "install", "-q"] + PY_PEERS.split(), check=True)
        elif not os.path.exists(py):
            sys.exit(f"compare: --venv {d} exists but has no bin/python")
        return py
    return sys.executable


def find_blender(opts):
    if opts["blender"]:
        return opts["blender"]
    if os.environ.get("RELIC_BLENDER"):
        return os.environ["RELIC_BLENDER"]
    return shutil.which("blender")


def main():
    opts = parse_args(sys.argv[1:])
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    relic = os.environ.get("RELIC")
    if relic and not os.path.isfile(relic):
        usage(f"RELIC={relic}: no such file (unset RELIC to build relic)")
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    atexit.register(cleanup)
    if not relic:
        print("building relic (cargo build --release --locked; set RELIC=path/to/relic to skip)",
              file=sys.stderr, flush=True)
        try:
            b = subprocess.run(["cargo", "build", "--release", "--locked", "-q"], cwd=root)
        except OSError as e:
            sys.exit(f"compare: cargo build --release --locked: {e} (set RELIC=path/to/relic)")
        if b.returncode != 0:
            sys.exit(f"compare: cargo build --release --locked failed ({b.returncode})")
        relic = os.path.join(root, "target", "release", "relic")
    n, rounds = opts["vertices"], opts["rounds"]
    notes = []
    # The scratch folder: the data (unless --keep) and the workers' temporary files.
    scratch = tempfile.mkdtemp(prefix="relic-compare-")
    SCRATCH.append(scratch)
    worker_tmp = os.path.join(scratch, "tmp")
    os.makedirs(worker_tmp)

    # ---- the peers
    py = peer_python(opts)
    pyw = Peer("python", [py, os.path.abspath(__file__), "--worker"], worker_tmp)
    have = pyw.ask(task="probe")
    blender = find_blender(opts)
    blw = None
    if blender:
        blw = Peer("blender", [blender, "-b", "--factory-startup", "--python-exit-code", "1",
                               "--python", os.path.abspath(__file__), "--", "--worker"],
                   worker_tmp)
        bl_have = blw.ask(task="probe")
        if not bl_have.get("ok", True) or "bpy" not in bl_have:
            notes.append(f"{blender} did not start as a worker; Blender rows skipped")
            blw.close(grace=5)
            blw = None
        else:
            have["blender"] = bl_have["bpy"]
    else:
        notes.append("Blender: not found (install Blender >= 3.6 and put `blender` on PATH, "
                     "set RELIC_BLENDER or give --blender PATH); Blender rows skipped")
    bpyw = None
    if opts["bpy_python"]:
        bpyw = Peer("bpy", [opts["bpy_python"], os.path.abspath(__file__), "--worker"], worker_tmp)
        b = bpyw.ask(task="probe")
        if "bpy" not in b:
            notes.append(f"--bpy-python {opts['bpy_python']}: no bpy module there (pip install bpy)")
            bpyw.close(grace=5)
            bpyw = None
        else:
            have["bpy module"] = b["bpy"]
    zstd = shutil.which("zstd")
    git = shutil.which("git")

    def missing(mod):
        return f"{mod} is missing in {py}; install with: {INSTALL}"

    # ---- header
    print(f"machine: {machine()}")
    vers = [first_line([relic, "--version"]) or "relic ?", f"Python {have.get('python')} ({py})"]
    for k in ("numpy", "trimesh", "pymeshlab", "point-cloud-utils", "fcpw"):
        vers.append(f"{k} {have[k]}" if k in have else f"{k} missing")
    if "blender" in have:
        vers.append(f"Blender {have['blender']} ({blender})")
    if "bpy module" in have:
        vers.append(f"bpy module {have['bpy module']} ({opts['bpy_python']})")
    vers.append((first_line([zstd, "--version"]) or "zstd ?").strip("* ") if zstd else "zstd missing")
    vers.append(first_line([git, "--version"]) if git else "git missing")
    print("versions: " + "; ".join(vers))
    print(f"data: relic demo --vertices {n}; {rounds} interleaved rounds; times are medians (min–max)")
    sys.stdout.flush()

    # ---- the data
    # The scratch folder is removed however the run ends (a failed step exits through sys.exit,
    # a signal through on_signal); --keep DIR is left.
    work = opts["keep"] or os.path.join(scratch, "data")
    os.makedirs(work, exist_ok=True)
    demo = os.path.join(work, "rib")
    if not os.path.exists(os.path.join(demo, ".relic")):
        run([relic, "-q", "demo", demo, "--vertices", str(n)])
    log = json.loads(run([relic, "-C", demo, "--json", "log"]))
    log.reverse()  # oldest first
    base_id, head_id = log[0]["id"], log[-1]["id"]
    poses = [c for c in log if c["op"].get("kind") == "pose"]
    posed_id = poses[-1]["id"] if poses else None
    stl_in = os.path.join(demo, "rib.stl")
    a_ply, b_ply = os.path.join(work, "a.ply"), os.path.join(work, "b.ply")
    run([relic, "-q", "-C", demo, "export", base_id, "-o", a_ply])
    run([relic, "-q", "-C", demo, "export", head_id, "-o", b_ply])
    case = os.path.join(work, "case")
    if posed_id:
        run([relic, "-q", "-C", demo, "blender", "export", posed_id, "-o", case])
    hashed = json.loads(run([relic, "--json", "hash", stl_in]))

    def stats(rev):
        m = json.loads(run([relic, "-C", demo, "--json", "show", rev]))["mesh"]
        return m["vertices"], m["triangles"]
    va, ta = stats(base_id)
    vb, tb = stats(head_id)
    print(f"history: {len(log)} commits; delineation {va} vertices / {ta} triangles, "
          f"final restoration {vb} / {tb}; rib.stl {os.path.getsize(stl_in)} bytes")
    sys.stdout.flush()

    # ---- interleaved rounds
    T = {k: [] for k in ("relic_hash", "trimesh", "blender_stl", "bpy_stl", "relic_export_base",
                         "relic_export_posed", "relic_lbs", "numpy_lbs", "blender_arm",
                         "relic_diff", "pymeshlab", "pcu", "fcpw")}
    values = {}
    extra = {}
    tmp_out = os.path.join(work, "out.stl")
    for r in range(rounds):
        print(f"round {r + 1}/{rounds} …", file=sys.stderr, flush=True)
        # STL import
        T["relic_hash"].append(timed([relic, "-q", "hash", stl_in]))
        if "trimesh" in have:
            x = pyw.ask(task="trimesh_load", path=stl_in)
            if x["ok"]:
                T["trimesh"].append(x["seconds"])
                extra["trimesh"] = x
            else:
                notes.append(f"trimesh.load: {x['error']}")
        if blw:
            x = blw.ask(task="blender_stl_import", path=stl_in)
            if x["ok"]:
                T["blender_stl"].append(x["seconds"])
                extra["blender_stl"] = x
            else:
                notes.append(f"Blender STL import: {x['error']}")
        if bpyw:
            x = bpyw.ask(task="blender_stl_import", path=stl_in)
            if x["ok"]:
                T["bpy_stl"].append(x["seconds"])
                extra["bpy_stl"] = x
            else:
                notes.append(f"bpy STL import: {x['error']}")
        # LBS
        if posed_id:
            tb0 = timed([relic, "-q", "-C", demo, "export", base_id, "-o", tmp_out])
            tp = timed([relic, "-q", "-C", demo, "export", posed_id, "-o", tmp_out])
            T["relic_export_base"].append(tb0)
            T["relic_export_posed"].append(tp)
            T["relic_lbs"].append(tp - tb0)
            if "numpy" in have:
                x = pyw.ask(task="numpy_lbs", case=case)
                if x["ok"]:
                    T["numpy_lbs"].append(x["seconds"])
                else:
                    notes.append(f"NumPy LBS: {x['error']}")
            if blw:
                x = blw.ask(task="blender_armature", case=case,
                            build_scene=os.path.join(root, "tests", "blender", "build_scene.py"))
                if x["ok"]:
                    T["blender_arm"].append(x["seconds"])
                    extra["blender_arm"] = x
                else:
                    notes.append(f"Blender Armature modifier: {x['error']}")
        # Surface distance
        t = time.perf_counter()
        d = json.loads(run([relic, "-C", demo, "--json", "diff", base_id, head_id]))
        T["relic_diff"].append(time.perf_counter() - t)
        values["relic"] = (d["hausdorff_mm"], d["mean_distance_mm"])
        # (peer, the worker's task, its timings, its row in the agreement table)
        for peer, task, key, label in (
                ("pymeshlab", "pymeshlab_distance", "pymeshlab", "pymeshlab"),
                ("point-cloud-utils", "pcu_distance", "pcu", "point-cloud-utils"),
                ("fcpw", "fcpw_distance", "fcpw", "fcpw (f32)")):
            # The two that read the PLY files through trimesh need it too.
            if peer not in have or (peer != "pymeshlab" and "trimesh" not in have):
                continue
            x = pyw.ask(task=task, a=a_ply, b=b_ply)
            if x["ok"]:
                T[key].append(x["seconds"])
                values[label] = (x["hausdorff"], x["mean"])
            else:
                notes.append(f"{peer}: {x['error']}")
    for w in (pyw, blw, bpyw):
        if w:
            w.close()

    # ---- the table
    rows = []  # (task, relic times, whether they are a difference, peer name, peer times, why)

    def row(task, rt, peer, pt, why=None, difference=False):
        rows.append((task, rt, difference, peer, pt, why))
    row("STL import (relic hash)", T["relic_hash"], joined("trimesh.load", have.get("trimesh")),
        T["trimesh"], None if "trimesh" in have else missing("trimesh"))
    if blw:
        how = extra.get("blender_stl", {}).get("how", "?")
        row("STL import", T["relic_hash"], joined("Blender", have["blender"], how), T["blender_stl"])
    else:
        row("STL import", T["relic_hash"], "Blender wm.stl_import", [], "Blender not found")
    if bpyw:
        how = extra.get("bpy_stl", {}).get("how", "?")
        row("STL import", T["relic_hash"], joined("bpy", have["bpy module"], how), T["bpy_stl"])
    if posed_id:
        row("LBS (export posed − base)", T["relic_lbs"], joined("NumPy", have.get("numpy")),
            T["numpy_lbs"], None if "numpy" in have else missing("numpy"), difference=True)
        if blw:
            row("LBS", T["relic_lbs"], joined("Blender", have["blender"], "Armature modifier"),
                T["blender_arm"], difference=True)
        else:
            row("LBS", T["relic_lbs"], "Blender Armature modifier", [], "Blender not found",
                difference=True)
    else:
        notes.append("the demo history has no pose step: LBS rows skipped")
    row("surface distance (relic diff)", T["relic_diff"],
        joined("pymeshlab", have.get("pymeshlab"), "Hausdorff filter"), T["pymeshlab"],
        None if "pymeshlab" in have else missing("pymeshlab"))
    row("surface distance", T["relic_diff"],
        joined("point-cloud-utils", have.get("point-cloud-utils"), "closest points"), T["pcu"],
        None if "point-cloud-utils" in have and "trimesh" in have else missing("point-cloud-utils"))
    row("surface distance", T["relic_diff"],
        joined("fcpw", have.get("fcpw"), "closest points (f32)"), T["fcpw"],
        None if "fcpw" in have and "trimesh" in have else missing("fcpw"))

    print()
    print(f"{'task':<30} {'relic':<28} {'peer':<56} {'peer time':<28} ratio")
    noisy = False
    for task, rt, difference, peer, pt, why in rows:
        if why or not pt:
            print(f"{task:<30} {fmt_s(rt):<28} {peer:<56} skipped: {why or 'it failed (see notes)'}")
            continue
        if within_noise(rt, difference):
            noisy = True
            ratio = "within noise"
        else:
            ratio = f"{statistics.median(pt) / statistics.median(rt):.2f}×"
        print(f"{task:<30} {fmt_s(rt):<28} {peer:<56} {fmt_s(pt):<28} {ratio}")
    print("ratio = peer median / relic median (above 1: relic is faster).")
    if noisy:
        print("within noise: relic's figure is the difference of two whole-process exports, and "
              "at this size it is inside the timing noise (its median is not above 0, or its "
              "min–max range reaches 0 or is wider than the median), so no ratio is given; "
              "cargo bench --bench retro times relic's LBS kernel alone.")
    print("relic is timed as a whole process (start, reading the store, writing the output); the "
          "peers inside their process, without interpreter start, imports or file loading.")
    got = [f"relic {hashed['vertices']} vertices / {hashed['triangles']} triangles"]
    for k, name in (("trimesh", "trimesh"), ("blender_stl", "Blender"), ("bpy_stl", "bpy")):
        if k in extra:
            got.append(f"{name} {extra[k]['vertices']} / {extra[k]['triangles']}")
    print("STL import of rib.stl (welded): " + ", ".join(got))
    if posed_id:
        print(f"relic LBS = export of the last pose step ({fmt_s(T['relic_export_posed'])}) minus export "
              f"of the delineation ({fmt_s(T['relic_export_base'])}), per round: reading the rig and "
              "weights, building the matrices and skinning. NumPy skins the same vertices with the "
              "same weights (relic blender export), with one random rigid transform per segment, "
              "from arrays already in memory; relic's kernel alone: cargo bench --bench retro.")
        if "blender_arm" in extra:
            print(f"Blender: depsgraph update after a pose change (view_layer.update), rig built from "
                  f"relic blender export with tests/blender/build_scene.py's functions in "
                  f"{extra['blender_arm']['built_in_s']:.1f} s (not counted).")

    # ---- agreement of the distances
    print()
    print(f"surface distance, delineation ↔ final restoration ({va}+{vb} vertices):")
    print(f"  {'':<20} {'Hausdorff (mm)':>20} {'mean (mm)':>20}")
    for k, (h, m) in values.items():
        print(f"  {k:<20} {h:>20.9f} {m:>20.9f}")
    if "relic" in values:
        rh, rm = values["relic"]
        for k, (h, m) in values.items():
            if k == "relic":
                continue
            eh, em = abs(h - rh) / max(abs(h), 1e-300), abs(m - rm) / max(abs(m), 1e-300)
            verdict = "agree" if eh <= REL_TOL and em <= REL_TOL else "!!! DISAGREE !!!"
            print(f"  relic vs {k}: relative difference Hausdorff {eh:.2e}, mean {em:.2e} "
                  f"(tolerance {REL_TOL:g}): {verdict}")
    sys.stdout.flush()

    # ---- store size
    print()
    print("store size:")
    fresh = os.path.join(work, "fresh")
    shutil.rmtree(fresh, ignore_errors=True)
    os.makedirs(fresh)
    shutil.copy(stl_in, os.path.join(fresh, "rib.stl"))
    run([relic, "-q", "-C", fresh, "init", "rib.stl"])
    s_init = du(os.path.join(fresh, ".relic"))
    s_all = du(os.path.join(demo, ".relic"))
    steps = len(log) - 1
    per_relic = (s_all - s_init) / max(steps, 1)
    stl_dir = os.path.join(work, "steps")
    os.makedirs(stl_dir, exist_ok=True)
    stl_sizes, z_sizes, z_by_content = [], [], {}
    for k, c in enumerate(log):
        p = os.path.join(stl_dir, f"{k:02d}.stl")
        run([relic, "-q", "-C", demo, "export", c["id"], "-o", p])
        stl_sizes.append(os.path.getsize(p))
        if zstd:
            key = (c["result"], os.path.getsize(p))
            if key not in z_by_content:
                z = subprocess.run([zstd, "-19", "-T0", "-q", "-c", p], stdout=subprocess.PIPE, check=True)
                z_by_content[key] = len(z.stdout)
            z_sizes.append(z_by_content[key])
    print(f"  relic: .relic after init {s_init} bytes, after the {len(log)} commits {s_all} bytes: "
          f"{per_relic:.0f} bytes per step")
    print(f"  binary STL per step: {statistics.mean(stl_sizes):.0f} bytes")
    if zstd:
        zm = statistics.mean(z_sizes)
        print(f"  zstd -19 of each step's STL: {zm:.0f} bytes per step "
              f"({zm / max(per_relic, 1):.1f}× relic's growth per step)")
    else:
        print("  zstd: not found (apt-get install zstd); row skipped")
    if git:
        g = os.path.join(work, "git-stl")
        shutil.rmtree(g, ignore_errors=True)
        os.makedirs(g)
        env = dict(os.environ, GIT_AUTHOR_NAME="b", GIT_AUTHOR_EMAIL="b@b", GIT_COMMITTER_NAME="b",
                   GIT_COMMITTER_EMAIL="b@b")
        subprocess.run([git, "init", "-q"], cwd=g, check=True, env=env)
        sizes = []
        for k in range(len(log)):
            shutil.copy(os.path.join(stl_dir, f"{k:02d}.stl"), os.path.join(g, "step.stl"))
            subprocess.run([git, "add", "step.stl"], cwd=g, check=True, env=env)
            subprocess.run([git, "commit", "-q", "--allow-empty", "-m", str(k)], cwd=g, check=True, env=env)
            if k == 0:
                subprocess.run([git, "gc", "-q", "--aggressive"], cwd=g, check=True, env=env)
                sizes.append(du(os.path.join(g, ".git")))
        subprocess.run([git, "gc", "-q", "--aggressive"], cwd=g, check=True, env=env)
        sizes.append(du(os.path.join(g, ".git")))
        per_git = (sizes[1] - sizes[0]) / max(steps, 1)
        print(f"  git, one binary STL per step (add + commit + gc --aggressive, as benches/remote.sh): "
              f".git after the first step {sizes[0]} bytes, after {len(log)} {sizes[1]} bytes: "
              f"{per_git:.0f} bytes per step ({per_git / max(per_relic, 1):.1f}× relic's)")
    else:
        print("  git: not found; row skipped")
    sys.stdout.flush()

    # ---- peak memory
    print()
    mesh_a = 12 * va + 12 * ta
    mesh_b = 12 * vb + 12 * tb
    mesh_in = 12 * hashed["vertices"] + 12 * hashed["triangles"]
    print(f"peak memory (/usr/bin/time -v, maximum resident set size); mesh = 12 B per vertex + 12 B "
          f"per triangle: delineation {mesh_a / 1e6:.1f} MB, final restoration {mesh_b / 1e6:.1f} MB")
    init_dir = os.path.join(work, "mem-init")
    shutil.rmtree(init_dir, ignore_errors=True)
    os.makedirs(init_dir)
    shutil.copy(stl_in, os.path.join(init_dir, "rib.stl"))
    mem = [
        ("init rib.stl", [relic, "-q", "-C", init_dir, "init", "rib.stl"], mesh_in, "the input mesh"),
        ("hash rib.stl", [relic, "-q", "hash", stl_in], mesh_in, "the input mesh"),
        ("export HEAD (.stl)", [relic, "-q", "-C", demo, "export", head_id, "-o", tmp_out], mesh_b,
         "the result"),
        ("verify --all", [relic, "-q", "-C", demo, "verify", "--all"], max(mesh_a, mesh_b),
         "the largest result"),
        ("diff delineation HEAD", [relic, "-q", "-C", demo, "diff", base_id, head_id], mesh_a + mesh_b,
         "the two meshes"),
    ]
    base_kib = peak_kib([relic, "--version"])
    print(f"  relic --version (the binary alone)  {base_kib / 1024:5.0f} MiB")
    for name, argv, size, what in mem:
        kib = peak_kib(argv)
        print(f"  relic {name:<24} {kib / 1024:8.0f} MiB  {kib * 1024 / size:5.1f}× {what} "
              f"({(kib - base_kib) * 1024 / size:.1f}× without the binary's own)")
    for note in dict.fromkeys(notes):
        print(f"note: {note}")


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    if args[:1] == ["--worker"]:
        Worker().serve()
    else:
        main()
