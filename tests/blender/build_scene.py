# Test and benchmark helper: build a .blend from a case folder in the Blender layout (base.obj,
# rig.json, weights.json, steps.json, as in fixtures/blender/<case>/ or `relic blender export`),
# with the steps as a legacy Pose Library or a keyed action, and write Blender's own evaluated
# mesh of every step.
#
#   blender -b --factory-startup --python-exit-code 1 --python build_scene.py -- \
#       CASE_DIR MODE OUT.blend [EVAL_DIR]
#
# MODE: poselib | action | none (no steps) | two-armatures | no-armature | no-weights
# EVAL_DIR/step_XX.obj (XX = 1, 2, ...): the evaluated mesh of step XX, mesh-object local space.

import json
import os
import sys
import time

import bpy

PROPS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


def read_obj(path):
    verts, faces = [], []
    with open(path, encoding="ascii") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append(tuple(float(x) for x in line.split()[1:4]))
            elif line.startswith("f "):
                faces.append(tuple(int(x.split("/")[0]) - 1 for x in line.split()[1:]))
    return verts, faces


def write_obj(path, co, faces):
    lines = []
    for i in range(len(co) // 3):
        lines.append("v %r %r %r" % (co[3 * i], co[3 * i + 1], co[3 * i + 2]))
    for f in faces:
        lines.append("f " + " ".join(str(v + 1) for v in f))
    with open(path, "w", encoding="ascii") as fh:
        fh.write("\n".join(lines) + "\n")


def set_xform(ob, rec):
    ob.rotation_mode = "QUATERNION"
    ob.location = rec["location"]
    ob.rotation_quaternion = rec["rotation_quaternion"]
    ob.scale = rec["scale"]


def activate(ob):
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)


def build_armature(name, rig, rest_pose):
    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(ob)
    set_xform(ob, rig["armature_object"])
    activate(ob)
    bpy.ops.object.mode_set(mode="EDIT")
    for b in rig["bones"]:
        eb = arm.edit_bones.new(b["name"])
        eb.head = b.get("edit_head", b["head_local"])
        eb.tail = b.get("edit_tail", b["tail_local"])
        eb.roll = b["roll"]
        if b["parent"]:
            eb.parent = arm.edit_bones[b["parent"]]
            eb.use_connect = b["use_connect"]
        eb.use_inherit_rotation = b["use_inherit_rotation"]
        eb.inherit_scale = b["inherit_scale"]
        eb.use_local_location = b["use_local_location"]
        eb.use_deform = b["use_deform"]
    bpy.ops.object.mode_set(mode="OBJECT")
    for n, ch in rest_pose.items():
        ob.pose.bones[n].rotation_mode = ch["rotation_mode"]
    return ob


def set_pose(arm_ob, pose):
    for n, ch in pose.items():
        pb = arm_ob.pose.bones[n]
        pb.rotation_mode = ch["rotation_mode"]
        for p in PROPS:
            setattr(pb, p, ch[p])


def key_pose(arm_ob, frame):
    for pb in arm_ob.pose.bones:
        for p in PROPS:
            pb.keyframe_insert(data_path=p, frame=frame, group=pb.name)


def evaluated(mesh_ob):
    import array
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    ev = mesh_ob.evaluated_get(dg)
    me = ev.to_mesh()
    co = array.array("f", [0.0]) * (3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co


def main():
    a = sys.argv[sys.argv.index("--") + 1:]
    case, mode, out = a[0], a[1], a[2]
    eval_dir = a[3] if len(a) > 3 else None
    t0 = time.time()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_set(1)
    rig = json.load(open(os.path.join(case, "rig.json")))
    weights = json.load(open(os.path.join(case, "weights.json")))
    steps = [s for s in json.load(open(os.path.join(case, "steps.json")))["steps"] if s["index"] >= 1]
    verts, faces = read_obj(os.path.join(case, "base.obj"))
    me = bpy.data.meshes.new("specimen")
    me.from_pydata(verts, [], faces)
    me.update()
    mesh_ob = bpy.data.objects.new(rig["mesh_object"]["name"] if mode != "no-armature" else "specimen", me)
    scene.collection.objects.link(mesh_ob)
    set_xform(mesh_ob, rig["mesh_object"])
    if mode == "no-armature":
        bpy.ops.wm.save_as_mainfile(filepath=out)
        return
    first = steps[0]["pose"] if steps else {}
    arm_ob = build_armature(rig["armature_object"]["name"], rig, first)
    if mode == "two-armatures":
        build_armature("second_rig", rig, first)
    if mode != "no-weights":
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
    if mode in ("poselib", "action"):
        for k, s in enumerate(steps):
            set_pose(arm_ob, s["pose"])
            key_pose(arm_ob, k + 1)
        act = arm_ob.animation_data.action
        act.name = "relic steps"
        if mode == "poselib":
            arm_ob.animation_data.action = None
            arm_ob.pose_library = act
            for k, s in enumerate(steps):
                m = act.pose_markers.new(s["name"])
                m.frame = k + 1
        scene.frame_end = max(1, len(steps))
    t_build = time.time()
    bpy.ops.wm.save_as_mainfile(filepath=out)
    t_save = time.time()
    if eval_dir:
        os.makedirs(eval_dir, exist_ok=True)
        for k, s in enumerate(steps):
            if mode == "action":
                scene.frame_set(k + 1)
            else:
                set_pose(arm_ob, s["pose"])
            write_obj(os.path.join(eval_dir, "step_%02d.obj" % (k + 1)), evaluated(mesh_ob), faces)
    print("relic-build: %d vertices, %d steps; build %.2f s, save %.2f s, evaluate+write %.2f s"
          % (len(verts), len(steps), t_build - t0, t_save - t_build, time.time() - t_save))


if __name__ == "__main__":
    main()
