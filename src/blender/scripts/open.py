# relic: build a .blend from a revision (run by `relic blender open`).
#
#   blender -b --factory-startup --python-exit-code 1 --python open.py -- WORK_DIR OUT.blend
#
# WORK_DIR holds what relic wrote: base.obj (the delineated mesh, vertex order kept), rig.json,
# weights.json, steps.json (the layout of the oracle files in fixtures/blender/), result.obj
# (the reconstruction stack's result, when there is one), colors.bin and open.json. The scene
# gets the mesh with its vertex groups and Armature modifier, the armature posed as at the
# revision, every pose step as a keyframe of one action (a pose marker and a timeline marker
# named after the step; on Blender <= 3.4 the action is also the legacy Pose Library), the
# result as a separate object, and the tension and provenance colours as colour attributes.

import array
import json
import os
import struct
import sys

import bpy
from mathutils import Matrix

# relic writes extract.py beside this script: its OBJ reader is the add-on's too.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from extract import read_obj  # noqa: E402

PROPS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


def load(work, name):
    with open(os.path.join(work, name), encoding="utf-8") as fh:
        return json.load(fh)


def new_mesh(name, co, faces):
    me = bpy.data.meshes.new(name)
    me.vertices.add(len(co) // 3)
    me.vertices.foreach_set("co", co)
    loops = array.array("i", (v for f in faces for v in f))
    starts, s = array.array("i"), 0
    for f in faces:
        starts.append(s)
        s += len(f)
    me.loops.add(len(loops))
    me.loops.foreach_set("vertex_index", loops)
    me.polygons.add(len(faces))
    me.polygons.foreach_set("loop_start", starts)
    if bpy.app.version < (4, 0, 0):  # later versions derive it from loop_start
        me.polygons.foreach_set("loop_total", array.array("i", (len(f) for f in faces)))
    me.update()
    me.validate(verbose=False, clean_customdata=False)
    return me


def set_xform(ob, rec):
    ob.rotation_mode = "QUATERNION"
    ob.location = rec["location"]
    ob.rotation_quaternion = rec["rotation_quaternion"]
    ob.scale = rec["scale"]


def place(ob, rec):
    """Gives `ob` exactly the world matrix relic holds: from its location, rotation and scale when
    Blender composes them back to it bit for bit, else as the parent inverse below an empty at
    the origin ("relic_frame"; Blender then multiplies by identities only, which is exact)."""
    set_xform(ob, rec)
    bpy.context.view_layer.update()
    want = [[float(x) for x in row] for row in rec["matrix_world"]]
    if [[float(x) for x in row] for row in ob.matrix_world] == want:
        return
    frame = bpy.data.objects.get("relic_frame")
    if frame is None:
        frame = bpy.data.objects.new("relic_frame", None)
        bpy.context.scene.collection.objects.link(frame)
    ob.location, ob.rotation_quaternion, ob.scale = (0, 0, 0), (1, 0, 0, 0), (1, 1, 1)
    ob.parent = frame
    ob.matrix_parent_inverse = Matrix(want)


def build_armature(name, rig):
    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(ob)
    place(ob, rig["armature_object"])
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    for b in rig["bones"]:
        eb = arm.edit_bones.new(b["name"])
        eb.head = b.get("edit_head", b["head_local"])
        eb.tail = b.get("edit_tail", b["tail_local"])
        eb.roll = b["roll"]
    for b in rig["bones"]:
        eb = arm.edit_bones[b["name"]]
        if b["parent"]:
            eb.parent = arm.edit_bones[b["parent"]]
            eb.use_connect = b["use_connect"]
        eb.use_inherit_rotation = b["use_inherit_rotation"]
        eb.inherit_scale = b["inherit_scale"]
        eb.use_local_location = b["use_local_location"]
        eb.use_deform = b["use_deform"]
    bpy.ops.object.mode_set(mode="OBJECT")
    return ob


def set_pose(arm_ob, pose):
    for n, ch in pose.items():
        pb = arm_ob.pose.bones[n]
        pb.rotation_mode = ch["rotation_mode"]
        for p in PROPS:
            setattr(pb, p, ch[p])


def srgb_to_linear(c):
    c = c / 255.0
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def add_colors(me, name, rgb):
    """A per-vertex byte colour attribute from sRGB bytes."""
    lut = [srgb_to_linear(i) for i in range(256)]
    attr = me.color_attributes.new(name, "BYTE_COLOR", "POINT")
    flat = array.array("f", (x for i in range(0, len(rgb), 3)
                             for x in (lut[rgb[i]], lut[rgb[i + 1]], lut[rgb[i + 2]], 1.0)))
    attr.data.foreach_set("color", flat)


def main():
    a = sys.argv[sys.argv.index("--") + 1:]
    work, out = a[0], a[1]
    meta = load(work, "open.json")
    rig = load(work, "rig.json")
    weights = load(work, "weights.json")
    steps = load(work, "steps.json")["steps"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    co, faces = read_obj(os.path.join(work, "base.obj"))
    mesh_ob = bpy.data.objects.new(meta["mesh"], new_mesh(meta["mesh"], co, faces))
    scene.collection.objects.link(mesh_ob)
    place(mesh_ob, rig["mesh_object"])
    arm_ob = build_armature(meta["armature"], rig)
    for g in sorted(weights["groups"], key=lambda g: g["index"]):
        vg = mesh_ob.vertex_groups.new(name=g["name"])
        by_w = {}
        for (v, w) in g["weights"]:
            by_w.setdefault(float(w), []).append(v)
        for w, vs in by_w.items():
            vg.add(vs, w, "REPLACE")
    rec = rig["armature_modifier"]
    mod = mesh_ob.modifiers.new(rec.get("name", "Armature"), "ARMATURE")
    mod.object = arm_ob
    for k in ("use_vertex_groups", "use_bone_envelopes", "use_deform_preserve_volume", "use_multi_modifier",
              "invert_vertex_group"):
        setattr(mod, k, bool(rec.get(k, k == "use_vertex_groups")))
    # The steps: one keyframe each, named by a pose marker and a timeline marker.
    if steps:
        arm_ob.animation_data_create()
        act = bpy.data.actions.new("relic steps")
        arm_ob.animation_data.action = act
        for k, s in enumerate(steps):
            set_pose(arm_ob, s["pose"])
            for pb in arm_ob.pose.bones:
                for p in PROPS:
                    pb.keyframe_insert(data_path=p, frame=k + 1, group=pb.name)
            act.pose_markers.new(s["name"]).frame = k + 1
            scene.timeline_markers.new(s["name"], frame=k + 1)
        for fc in act.fcurves:
            for kp in fc.keyframe_points:
                kp.interpolation = "CONSTANT"
        if hasattr(arm_ob, "pose_library"):
            arm_ob.pose_library = act
        scene.frame_start, scene.frame_end = 1, len(steps)
        scene.frame_set(len(steps))
    # The reconstruction stack's result.
    if meta.get("result"):
        rco, rfaces = read_obj(os.path.join(work, "result.obj"))
        res_ob = bpy.data.objects.new(meta["result"], new_mesh(meta["result"], rco, rfaces))
        scene.collection.objects.link(res_ob)
        place(res_ob, rig["mesh_object"])
        # Read back by `relic blender import`: the result relic computed, the posed mesh it was
        # computed from, and the revision, so an unchanged object is recognised and an edited
        # one is recorded on the right pose.
        res_ob["relic_result"] = meta["result_hash"]
        res_ob["relic_posed"] = meta["posed_hash"]
        res_ob["relic_revision"] = meta["revision"]
        res_ob["relic_message"] = meta["message"]
        res_ob["relic_recon"] = ",".join(meta.get("recon_kinds") or [])
    # Colours (per result vertex).
    with open(os.path.join(work, "colors.bin"), "rb") as fh:
        data = fh.read()
    (n,) = struct.unpack_from("<I", data, 0)
    target = bpy.data.objects[meta["colors_on"]].data
    if n == len(target.vertices):
        for k, name in enumerate(meta["color_attributes"]):
            add_colors(target, name, data[4 + 3 * n * k:4 + 3 * n * (k + 1)])
    bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, compress=False)
    print("relic-open: %d vertices, %d bones, %d steps, result object: %s"
          % (len(co) // 3, len(rig["bones"]), len(steps), meta.get("result") or "none"))


main()
