# relic for Blender: record a restoration in a relic repository from inside Blender.
#
# Written by `relic blender addon -o relic_addon.zip`; install it with Preferences > Add-ons >
# Install (Blender 3.4, legacy add-on) or Get Extensions > Install from Disk (Blender 4.2+).
# Every action runs the relic program (the add-on's preferences, else `relic` on PATH) with an
# argument list and shows its errors in the report area. The sidebar tab "relic" of the 3D
# viewport holds the repository folder, its log and the buttons.

bl_info = {
    "name": "relic",
    "author": "relic developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D Viewport > Sidebar > relic",
    "description": "Record a fossil restoration (armature poses, sculpts) in a relic repository",
    "category": "Object",
}

import array
import json
import os
import shutil
import struct
import subprocess
import tempfile

import bpy
from bpy.props import CollectionProperty, EnumProperty, IntProperty, PointerProperty, StringProperty

from . import extract

PROPS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


class RelicError(Exception):
    pass


# ---------------------------------------------------------------- running relic


def relic_program(context):
    addon = context.preferences.addons.get(__package__)
    path = addon.preferences.relic_path if addon else ""
    if path:
        return bpy.path.abspath(path)
    found = shutil.which("relic")
    if not found:
        raise RelicError("relic is not on PATH; set its path in the add-on's preferences")
    return found


def repository(context, create=False):
    path = bpy.path.abspath(context.scene.relic.repository)
    if not context.scene.relic.repository:
        raise RelicError("set the repository folder in the relic tab first")
    if create:
        os.makedirs(path, exist_ok=True)
    elif not os.path.isdir(path):
        raise RelicError("the repository folder %s does not exist" % path)
    return path


def run_relic(context, *args, create=False):
    """Runs `relic -C REPOSITORY ARGS…`; returns the finished process (any exit code)."""
    cmd = [relic_program(context), "-C", repository(context, create), *args]
    try:
        return subprocess.run(cmd, stdin=subprocess.DEVNULL, capture_output=True, text=True)
    except OSError as e:
        raise RelicError("cannot run %s: %s" % (cmd[0], e))


def show_output(context, title, lines):
    """Every line of a relic command's output in the text "relic output" (Text Editor) and, with
    a window, in a popup."""
    text = bpy.data.texts.get("relic output") or bpy.data.texts.new("relic output")
    text.clear()
    text.write("\n".join(lines) + "\n")
    wm = context.window_manager
    if context.window is not None and not bpy.app.background:
        def draw(menu, _context):
            for line in lines:
                menu.layout.label(text=line)
        wm.popup_menu(draw, title=title)
    return text


def relic(context, *args, create=False):
    """Runs `relic -C REPOSITORY ARGS…` and returns its standard output."""
    p = run_relic(context, *args, create=create)
    if p.returncode != 0:
        raise RelicError(p.stderr.strip() or "relic %s exited with %d" % (args[0], p.returncode))
    return p.stdout


# ---------------------------------------------------------------- the scene


def mesh_and_armature(context):
    ob = context.active_object
    if ob is None or ob.type != "MESH":
        raise RelicError("make the restoration's mesh the active object (active: %s)"
                         % (repr(ob.name) if ob else "none"))
    mod = next((m for m in ob.modifiers if m.type == "ARMATURE" and m.object), None)
    if mod is None:
        raise RelicError("mesh %r has no Armature modifier with an armature" % ob.name)
    return ob, mod.object


def write_steps(path, arm, message):
    """The armature's current pose as steps.json with one step named `message`."""
    _, _, steps = extract.pose_steps(arm, "current", [])
    for s in steps:
        s["name"] = message
        s.pop("rig_file", None)
        s.pop("weights_file", None)
    extract.write_json(path, {"format": extract.FORMAT, "steps": steps})


def evaluated(ob):
    """The object's evaluated vertices (mesh-object space, vertex order kept) and polygons."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    me = ev.to_mesh()
    co = array.array("f", [0.0]) * (3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    faces = [tuple(p.vertices) for p in me.polygons]
    ev.to_mesh_clear()
    return co, faces


def fan(faces):
    """Polygons fanned into triangles, as relic reads them."""
    return [(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)]


def read_ply(path):
    """relic's binary PLY: float positions, uchar colours, triangles."""
    with open(path, "rb") as fh:
        data = fh.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split("\n")
    nv = int(next(h for h in header if h.startswith("element vertex")).split()[2])
    nf = int(next(h for h in header if h.startswith("element face")).split()[2])
    co, colors, faces = array.array("f"), [], []
    for (x, y, z, r, g, b) in struct.iter_unpack("<fffBBB", data[end:end + 15 * nv]):
        co.extend((x, y, z))
        colors.append((r, g, b))
    for (_, a, b, c) in struct.iter_unpack("<BIII", data[end + 15 * nv:end + 15 * nv + 13 * nf]):
        faces.append((a, b, c))
    return co, faces, colors


def replace_mesh_object(context, name, like, co, faces):
    """A mesh object `name` with these vertices, placed like `like` (an existing one is replaced)."""
    old = bpy.data.objects.get(name)
    if old is not None:
        bpy.data.objects.remove(old)
    me = bpy.data.meshes.new(name)
    me.from_pydata([co[3 * i:3 * i + 3] for i in range(len(co) // 3)], [], faces)
    me.update()
    ob = bpy.data.objects.new(name, me)
    context.scene.collection.objects.link(ob)
    ob.matrix_world = like.matrix_world.copy()
    return ob


def refresh_log(context):
    settings = context.scene.relic
    entries = json.loads(relic(context, "log", "--json"))
    tags = {}
    for line in relic(context, "tag").splitlines():
        parts = line.split()
        if len(parts) == 2:
            tags.setdefault(parts[1], []).append(parts[0])
    settings.log.clear()
    for e in entries:
        item = settings.log.add()
        item.commit = e["id"]
        item.message = e["message"].splitlines()[0] if e["message"] else ""
        item.result = e["result"]
        item.tags = ", ".join(t for short, names in tags.items() if e["id"].startswith(short) for t in names)


# ---------------------------------------------------------------- operators


class RelicOperator:
    """Runs `act`; a RelicError becomes an error in the report area."""

    def execute(self, context):
        try:
            message = self.act(context)
        except (RelicError, extract.Fail) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        try:
            refresh_log(context)
        except RelicError:
            pass
        if message:
            self.report({"INFO"}, message)
        return {"FINISHED"}


class RELIC_OT_init(RelicOperator, bpy.types.Operator):
    """Start a repository from the active mesh and the armature of its Armature modifier"""
    bl_idname = "relic.init"
    bl_label = "Init"

    def act(self, context):
        mesh, arm = mesh_and_armature(context)
        with tempfile.TemporaryDirectory(prefix="relic-") as tmp:
            found = extract.export_scene(tmp, mesh.name, arm.name, "current", base_obj=True)
            relic(context, "init", os.path.join(tmp, "base.obj"), "-m", "delineation of %s" % mesh.name,
                  create=True)
            relic(context, "rig", "import", "--format", "blender", os.path.join(tmp, "rig.json"),
                  "-m", "armature %s" % arm.name)
            relic(context, "weights", "import", "--format", "blender", os.path.join(tmp, "weights.json"),
                  "-m", "vertex groups of %s" % mesh.name)
        context.view_layer.objects.active = mesh  # reading the rolls made the armature active
        return "recorded %r (%d vertices), %r (%d bones), %d vertex groups" % (
            mesh.name, found["vertices"], arm.name, len(found["bones"]), len(found["vertex_groups"]))


class RELIC_OT_record_pose(RelicOperator, bpy.types.Operator):
    """Record the armature's current pose as a step"""
    bl_idname = "relic.record_pose"
    bl_label = "Record pose"
    message: StringProperty(name="Message", default="pose")

    def act(self, context):
        _, arm = mesh_and_armature(context)
        with tempfile.TemporaryDirectory(prefix="relic-") as tmp:
            path = os.path.join(tmp, "steps.json")
            write_steps(path, arm, self.message)
            relic(context, "pose", "import", "--format", "blender", path)
        return "recorded the pose of %r: %s" % (arm.name, self.message)


class RELIC_OT_commit_mesh(RelicOperator, bpy.types.Operator):
    """Record the active mesh's current (evaluated) geometry, e.g. after sculpting"""
    bl_idname = "relic.commit_mesh"
    bl_label = "Commit mesh"
    message: StringProperty(name="Message", default="sculpt")
    kind: EnumProperty(name="Kind", default="sculpt", items=[
        ("sculpt", "Sculpt", "Sculpting missing pieces or edges"),
        ("infill", "Infill", "Infilling fractures or missing patches"),
        ("smooth", "Smooth", "Smoothing"),
        ("other", "Other", "Anything else")])

    def act(self, context):
        mesh, _ = mesh_and_armature(context)
        with tempfile.TemporaryDirectory(prefix="relic-") as tmp:
            path = os.path.join(tmp, "mesh.obj")
            extract.write_obj(path, *evaluated(mesh))
            relic(context, "commit", "--mesh", path, "-m", self.message, "--kind", self.kind)
        return "recorded the geometry of %r: %s" % (mesh.name, self.message)


class RELIC_OT_checkout(RelicOperator, bpy.types.Operator):
    """Bring a revision back: the delineated mesh, the armature posed as it was, and the result
    as a separate object when reconstruction changed it"""
    bl_idname = "relic.checkout"
    bl_label = "Checkout"
    revision: StringProperty(name="Revision", default="HEAD")

    def act(self, context):
        mesh, arm = mesh_and_armature(context)
        with tempfile.TemporaryDirectory(prefix="relic-") as tmp:
            relic(context, "blender", "export", self.revision, "-o", tmp)
            relic(context, "export", self.revision, "-o", os.path.join(tmp, "result.obj"))
            co, _ = extract.read_obj(os.path.join(tmp, "base.obj"))
            if len(co) != 3 * len(mesh.data.vertices):
                raise RelicError("%s has %d vertices, mesh %r has %d" % (
                    self.revision, len(co) // 3, mesh.name, len(mesh.data.vertices)))
            with open(os.path.join(tmp, "steps.json"), encoding="utf-8") as fh:
                steps = json.load(fh)["steps"]
            mesh.data.vertices.foreach_set("co", co)
            mesh.data.update()
            for name, ch in steps[-1]["pose"].items():
                pb = arm.pose.bones.get(name)
                if pb is not None:
                    pb.rotation_mode = ch["rotation_mode"]
                    for p in PROPS:
                        setattr(pb, p, ch[p])
            context.view_layer.update()
            rco, rfaces = extract.read_obj(os.path.join(tmp, "result.obj"))
            pco, pfaces = evaluated(mesh)
            name = mesh.name + "_result"
            if rco == pco and rfaces == fan(pfaces):
                old = bpy.data.objects.get(name)
                if old is not None:
                    bpy.data.objects.remove(old)
                return "checked out %s: the armature's pose gives its result" % self.revision
            replace_mesh_object(context, name, mesh, rco, rfaces)
        return "checked out %s; its reconstructed result is %r" % (self.revision, name)


class RELIC_OT_verify(RelicOperator, bpy.types.Operator):
    """Re-evaluate every commit and compare with its recorded result (relic verify --all)"""
    bl_idname = "relic.verify"
    bl_label = "Verify"

    def act(self, context):
        p = run_relic(context, "verify", "--all")
        lines = [l for l in (p.stdout + p.stderr).splitlines() if l.strip()]
        show_output(context, "relic verify --all", lines)
        # Every line reaches the Info editor; a mismatch is an error, naming each failing commit.
        bad = p.returncode != 0
        for line in lines:
            self.report({"ERROR"} if bad and not line.startswith("ok") else {"INFO"}, line)
        if bad:
            raise RelicError("relic verify failed (exit %d): %s (every line in the text \"relic output\")"
                             % (p.returncode, lines[-1] if lines else "no output"))
        return "%s (every line in the text \"relic output\")" % (lines[-1] if lines else "verified")


class RELIC_OT_diff(RelicOperator, bpy.types.Operator):
    """A heatmap mesh of the current state: each vertex coloured by its distance to a revision"""
    bl_idname = "relic.diff"
    bl_label = "Diff"
    revision: StringProperty(name="Revision", default="HEAD~1")

    def act(self, context):
        mesh, _ = mesh_and_armature(context)
        with tempfile.TemporaryDirectory(prefix="relic-") as tmp:
            path = os.path.join(tmp, "diff.ply")
            relic(context, "export", "HEAD", "--color", "diff:" + self.revision, "-o", path)
            co, faces, colors = read_ply(path)
        ob = replace_mesh_object(context, mesh.name + "_diff", mesh, co, faces)
        lin = [srgb_to_linear(i) for i in range(256)]
        attr = ob.data.color_attributes.new("relic_diff", "BYTE_COLOR", "POINT")
        attr.data.foreach_set("color", [x for (r, g, b) in colors for x in (lin[r], lin[g], lin[b], 1.0)])
        return "%r: distance of HEAD to %s, blue 0 to red at the largest" % (ob.name, self.revision)


def srgb_to_linear(i):
    c = i / 255.0
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


class RELIC_OT_refresh(RelicOperator, bpy.types.Operator):
    """Read the repository's log again"""
    bl_idname = "relic.refresh"
    bl_label = "Refresh"

    def act(self, context):
        refresh_log(context)


# ---------------------------------------------------------------- settings and the panel


class RelicPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__
    relic_path: StringProperty(name="relic program", subtype="FILE_PATH",
                               description="The relic executable (empty: relic on PATH)")

    def draw(self, context):
        self.layout.prop(self, "relic_path")


class RelicLogItem(bpy.types.PropertyGroup):
    commit: StringProperty()
    message: StringProperty()
    result: StringProperty()
    tags: StringProperty()


class RelicSettings(bpy.types.PropertyGroup):
    repository: StringProperty(name="Repository", subtype="DIR_PATH", description="The relic repository folder")
    log: CollectionProperty(type=RelicLogItem)
    log_index: IntProperty()
    message: StringProperty(name="Message", default="pose")


class RELIC_UL_log(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row()
        row.label(text=item.message)
        row.label(text=item.commit[:8] + (" (%s)" % item.tags if item.tags else ""))
        row.label(text=item.result.split(":")[-1][:8])


class RELIC_PT_panel(bpy.types.Panel):
    bl_label = "relic"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "relic"

    def draw(self, context):
        s = context.scene.relic
        col = self.layout.column()
        col.prop(s, "repository")
        row = col.row()
        row.operator("relic.init")
        row.operator("relic.refresh")
        col.template_list("RELIC_UL_log", "", s, "log", s, "log_index")
        selected = s.log[s.log_index].commit if 0 <= s.log_index < len(s.log) else "HEAD"
        col.prop(s, "message")
        col.operator("relic.record_pose").message = s.message
        col.operator("relic.commit_mesh").message = s.message
        row = col.row()
        row.operator("relic.checkout").revision = selected
        row.operator("relic.diff").revision = selected
        col.operator("relic.verify")


CLASSES = (RelicPreferences, RelicLogItem, RelicSettings, RELIC_UL_log, RELIC_PT_panel, RELIC_OT_init,
           RELIC_OT_record_pose, RELIC_OT_commit_mesh, RELIC_OT_checkout, RELIC_OT_verify, RELIC_OT_diff,
           RELIC_OT_refresh)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.relic = PointerProperty(type=RelicSettings)


def unregister():
    del bpy.types.Scene.relic
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
