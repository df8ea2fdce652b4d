# relic: read a restoration out of a .blend (run by `relic blender import`).
#
#   blender -b --factory-startup SCENE.blend --python-exit-code 1 --python extract.py -- \
#       OUT_DIR MESH_NAME ARMATURE_NAME STEPS_SOURCE
#
# (empty names: choose automatically; STEPS_SOURCE is poselib, action, markers, current or "").
# Writes into OUT_DIR: base.bin (the undeformed mesh in Blender's vertex order), rig.json,
# weights.json, steps.json (the layout of the oracle files in fixtures/blender/) and
# report.json (what was found and ignored, or the reason nothing could be read).
# Every float written is the float32 Blender holds, as Python's shortest repr.

import array
import json
import os
import struct
import sys

import bpy

FORMAT = "blender-armature-oracle-v1"


def args():
    a = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    while len(a) < 4:
        a.append("")
    return a[0], a[1], a[2], a[3]


def vl(v):
    return [float(x) for x in v]


def m4(m):
    return [[float(m[i][j]) for j in range(4)] for i in range(4)]


def write_json(path, obj, indent=None):
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=indent, ensure_ascii=False, allow_nan=False)
        fh.write("\n")


class Fail(Exception):
    pass


def names(obs):
    return ", ".join(repr(o.name) for o in obs) or "none"


def choose(mesh_name, arm_name):
    objects = list(bpy.data.objects)
    arms = [o for o in objects if o.type == "ARMATURE"]
    meshes = [o for o in objects if o.type == "MESH"]
    found = "objects: " + (", ".join("%r (%s)" % (o.name, o.type.lower()) for o in objects) or "none")
    if arm_name:
        arm = bpy.data.objects.get(arm_name)
        if arm is None or arm.type != "ARMATURE":
            raise Fail("no armature object named %r (armatures: %s; %s)" % (arm_name, names(arms), found))
    elif not arms:
        raise Fail("the file has no armature object (%s)" % found)
    elif len(arms) > 1:
        raise Fail("the file has %d armature objects (%s); choose one with --armature" % (len(arms), names(arms)))
    else:
        arm = arms[0]

    def arm_mod(o):
        for m in o.modifiers:
            if m.type == "ARMATURE" and m.object == arm:
                return m
        return None

    if mesh_name:
        mesh = bpy.data.objects.get(mesh_name)
        if mesh is None or mesh.type != "MESH":
            raise Fail("no mesh object named %r (meshes: %s; %s)" % (mesh_name, names(meshes), found))
    else:
        deformed = [o for o in meshes if arm_mod(o) is not None]
        if len(deformed) == 1:
            mesh = deformed[0]
        elif len(deformed) > 1:
            raise Fail("%d meshes are deformed by armature %r (%s); choose one with --mesh"
                       % (len(deformed), arm.name, names(deformed)))
        elif len(meshes) == 1:
            mesh = meshes[0]
        elif not meshes:
            raise Fail("the file has no mesh object (%s)" % found)
        else:
            raise Fail("no mesh has an Armature modifier on %r, and there are %d meshes (%s); choose one with --mesh"
                       % (arm.name, len(meshes), names(meshes)))
    return arm, mesh, arm_mod(mesh), found


def activate(ob):
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)


def edit_rolls(arm_ob, warnings):
    """The edit bones' armature-space head, tail and roll: the inputs of Blender's rest matrices."""
    try:
        if arm_ob.name not in bpy.context.view_layer.objects:
            raise RuntimeError("not in the view layer")
        arm_ob.hide_set(False)
        activate(arm_ob)
        bpy.ops.object.mode_set(mode="EDIT")
        info = {eb.name: (vl(eb.head), vl(eb.tail), float(eb.roll)) for eb in arm_ob.data.edit_bones}
        bpy.ops.object.mode_set(mode="OBJECT")
        return info
    except RuntimeError as e:
        warnings.append("armature %r could not enter edit mode (%s); rolls derived from the rest matrices"
                        % (arm_ob.name, e))
        out = {}
        for b in arm_ob.data.bones:
            roll = bpy.types.Bone.AxisRollFromMatrix(b.matrix_local.to_3x3(), axis=b.y_axis)[1] \
                if hasattr(bpy.types.Bone, "AxisRollFromMatrix") else 0.0
            out[b.name] = (vl(b.head_local), vl(b.tail_local), float(roll))
        return out


def xform(ob, ob_eval):
    return {
        "name": ob.name,
        "parent": ob.parent.name if ob.parent else None,
        "location": vl(ob.location),
        "rotation_mode": ob.rotation_mode,
        "rotation_quaternion": vl(ob.matrix_basis.to_quaternion()) if ob.rotation_mode != "QUATERNION"
        else vl(ob.rotation_quaternion),
        "scale": vl(ob.scale),
        "matrix_world": m4(ob_eval.matrix_world),
    }


def channel(pb):
    return {
        "rotation_mode": pb.rotation_mode,
        "location": vl(pb.location),
        "rotation_quaternion": vl(pb.rotation_quaternion),
        "rotation_euler": vl(pb.rotation_euler),
        "rotation_axis_angle": vl(pb.rotation_axis_angle),
        "scale": vl(pb.scale),
    }


PROPS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


def bone_curves(action, arm_ob):
    """(bone, property, index, fcurve) of every F-curve of a pose channel."""
    out = []
    for fc in action.fcurves:
        p = fc.data_path
        if not p.startswith('pose.bones["'):
            continue
        end = p.rfind('"].')
        if end < 0:
            continue
        bone = p[len('pose.bones["'):end].replace('\\"', '"').replace("\\\\", "\\")
        prop = p[end + 3:]
        if prop in PROPS and bone in arm_ob.pose.bones:
            out.append((bone, prop, fc.array_index, fc))
    return out


def pose_steps(arm_ob, source, warnings):
    scene = bpy.context.scene
    bones = [b.name for b in arm_ob.data.bones]
    available = []
    lib = getattr(arm_ob, "pose_library", None)
    if lib is not None and len(lib.pose_markers):
        available.append("poselib")
    action = arm_ob.animation_data.action if arm_ob.animation_data else None
    keyed = sorted({kp.co[0] for (_, _, _, fc) in (bone_curves(action, arm_ob) if action else [])
                    for kp in fc.keyframe_points})
    if keyed:
        available.append("action")
    if len(scene.timeline_markers):
        available.append("markers")
    available.append("current")
    if not source:
        source = available[0]
    if source not in available:
        raise Fail("the file has no %s steps (it has: %s)" % (
            {"poselib": "Pose Library", "action": "keyed action", "markers": "timeline marker"}.get(source, source),
            ", ".join(available)))
    steps = []

    def evaluated_pose():
        bpy.context.view_layer.update()
        dg = bpy.context.evaluated_depsgraph_get()
        ev = arm_ob.evaluated_get(dg)
        return {n: channel(ev.pose.bones[n]) for n in bones}

    if source == "poselib":
        curves = bone_curves(lib, arm_ob)
        # Each marker's pose is applied on top of the previous one, starting at rest.
        state = {n: channel(arm_ob.pose.bones[n]) for n in bones}
        for n in bones:
            state[n].update({"location": [0.0, 0.0, 0.0], "rotation_quaternion": [1.0, 0.0, 0.0, 0.0],
                             "rotation_euler": [0.0, 0.0, 0.0], "rotation_axis_angle": [0.0, 0.0, 1.0, 0.0],
                             "scale": [1.0, 1.0, 1.0]})
        markers = sorted(lib.pose_markers, key=lambda m: m.frame)
        for m in markers:
            changed = []
            for (bone, prop, idx, fc) in curves:
                # the value Blender stores (float32), as the pose library applies it
                pb = arm_ob.pose.bones[bone]
                arr = getattr(pb, prop)
                arr[idx] = fc.evaluate(m.frame)
                state[bone][prop][idx] = float(arr[idx])
                if bone not in changed:
                    changed.append(bone)
            steps.append({"name": m.name, "frame": m.frame, "changed_bones": changed,
                          "pose": json.loads(json.dumps(state))})
    elif source in ("action", "markers"):
        if source == "action":
            frames = keyed
            label = {}
            for m in scene.timeline_markers:
                label.setdefault(float(m.frame), m.name)
            named = [(f, label.get(float(f), "frame %g" % f)) for f in frames]
        else:
            named = [(float(m.frame), m.name) for m in sorted(scene.timeline_markers, key=lambda m: m.frame)]
        for (f, name) in named:
            whole = int(f // 1)
            scene.frame_set(whole, subframe=f - whole)
            steps.append({"name": name, "frame": f, "changed_bones": [], "pose": evaluated_pose()})
    else:
        steps.append({"name": "current pose", "frame": scene.frame_current, "changed_bones": [],
                      "pose": evaluated_pose()})
    out = []
    prev = None
    for i, s in enumerate(steps):
        if not s["changed_bones"]:
            s["changed_bones"] = [n for n in bones if prev is None or s["pose"][n] != prev[n]]
        prev = s["pose"]
        out.append({"index": i + 1, "name": s["name"], "description": None, "stage": "A",
                    "rig_file": "rig.json", "weights_file": "weights.json", "frame": s["frame"],
                    "changed_bones": s["changed_bones"], "pose": s["pose"]})
    return source, available, out


def write_obj(path, co, polygons):
    """An OBJ of coordinates (flat, float32 values) and polygons (vertex tuples), exact floats."""
    with open(path, "w", encoding="ascii") as fh:
        fh.write("# written by relic's Blender script\n")
        for i in range(len(co) // 3):
            fh.write("v %r %r %r\n" % (co[3 * i], co[3 * i + 1], co[3 * i + 2]))
        for p in polygons:
            fh.write("f " + " ".join(str(v + 1) for v in p) + "\n")


def read_obj(path):
    """The coordinates (flat, float32 values) and polygons (vertex tuples) of an OBJ relic wrote."""
    co, faces = array.array("f"), []
    with open(path, encoding="ascii") as fh:
        for line in fh:
            if line.startswith("v "):
                co.extend(float(x) for x in line.split()[1:4])
            elif line.startswith("f "):
                faces.append(tuple(int(x.split("/")[0]) - 1 for x in line.split()[1:]))
    return co, faces


def run():
    out_dir, mesh_name, arm_name, source = args()
    export_scene(out_dir, mesh_name, arm_name, source)


def export_scene(out_dir, mesh_name, arm_name, source, base_obj=False):
    """Writes the base mesh (base.bin, or base.obj), rig.json, weights.json, steps.json and
    report.json for the chosen objects; raises Fail when they cannot be read. Returns the report."""
    warnings = []
    ignored = []
    arm_ob, mesh_ob, mod, found = choose(mesh_name, arm_name)
    bone_names = [b.name for b in arm_ob.data.bones]
    if not bone_names:
        raise Fail("armature %r has no bones" % arm_ob.name)
    me = mesh_ob.data
    # Weights first: a mesh without them cannot be restored by this armature.
    groups = [{"index": vg.index, "name": vg.name, "weights": []} for vg in mesh_ob.vertex_groups]
    in_groups = 0
    for v in me.vertices:
        if len(v.groups):
            in_groups += 1
        for ge in v.groups:
            groups[ge.group]["weights"].append([v.index, float(ge.weight)])
    for g in groups:
        g["weights"].sort(key=lambda e: e[0])
    bone_groups = [g["name"] for g in groups if g["name"] in arm_ob.data.bones and g["weights"]]
    if not bone_groups:
        raise Fail("mesh %r has no vertex weights for the bones of %r (vertex groups: %s; bones: %s)" % (
            mesh_ob.name, arm_ob.name, ", ".join(repr(g["name"]) for g in groups) or "none",
            ", ".join(repr(n) for n in bone_names)))
    # What relic does not evaluate.
    mods = list(mesh_ob.modifiers)
    if mod is None:
        warnings.append("mesh %r has no Armature modifier on %r; relic deforms it with default settings"
                        % (mesh_ob.name, arm_ob.name))
        modrec = {"name": "Armature", "type": "ARMATURE", "object": arm_ob.name, "use_vertex_groups": True,
                  "use_bone_envelopes": False, "use_deform_preserve_volume": False, "use_multi_modifier": False,
                  "vertex_group": "", "invert_vertex_group": False, "stack_position": 0, "other_modifiers": []}
    else:
        others = [m for m in mods if m != mod]
        modrec = {"name": mod.name, "type": mod.type, "object": arm_ob.name,
                  "use_vertex_groups": bool(mod.use_vertex_groups),
                  "use_bone_envelopes": bool(mod.use_bone_envelopes),
                  "use_deform_preserve_volume": bool(mod.use_deform_preserve_volume),
                  "use_multi_modifier": bool(mod.use_multi_modifier),
                  "vertex_group": mod.vertex_group, "invert_vertex_group": bool(mod.invert_vertex_group),
                  "stack_position": mods.index(mod),
                  "other_modifiers": ["%s (%s)" % (m.name, m.type) for m in others]}
        if mod.vertex_group:
            raise Fail("the Armature modifier %r of %r is limited to vertex group %r; relic deforms every vertex"
                       % (mod.name, mesh_ob.name, mod.vertex_group))
        for m in others:
            ignored.append("modifier %r (%s) on %r" % (m.name, m.type, mesh_ob.name))
    if me.shape_keys is not None and len(me.shape_keys.key_blocks) > 1:
        ignored.append("%d shape keys on %r (the basis is read)" % (len(me.shape_keys.key_blocks) - 1, mesh_ob.name))
    for pb in arm_ob.pose.bones:
        for c in pb.constraints:
            ignored.append("constraint %r (%s) on bone %r" % (c.name, c.type, pb.name))
    for o in (arm_ob, mesh_ob):
        for c in o.constraints:
            ignored.append("constraint %r (%s) on object %r" % (c.name, c.type, o.name))
    for b in arm_ob.data.bones:
        if b.bbone_segments > 1:
            ignored.append("bone %r has %d B-bone segments; relic deforms it as a plain bone"
                           % (b.name, b.bbone_segments))
    if arm_ob.data.pose_position != "POSE":
        warnings.append("armature %r is in rest position; relic records the poses anyway" % arm_ob.name)
    # The base mesh: undeformed vertices in Blender's order, polygons by their loops.
    nv, npoly, nl, (co, starts, totals, loops) = mesh_arrays(me)
    if base_obj:
        polys = [tuple(loops[starts[p]:starts[p] + totals[p]]) for p in range(npoly)]
        write_obj(os.path.join(out_dir, "base.obj"), co, polys)
    else:
        write_base_bin(os.path.join(out_dir, "base.bin"), nv, npoly, nl, (co, starts, totals, loops))
    return finish_export(out_dir, arm_ob, mesh_ob, modrec, groups, in_groups, nv, npoly, bone_names,
                         source, found, ignored, warnings)


def polygon_sizes(me):
    """The loop count of each polygon of `me`."""
    totals = array.array("I", [0]) * len(me.polygons)
    me.polygons.foreach_get("loop_total", totals)
    return totals


def mesh_arrays(me):
    """The vertex, polygon and loop counts of `me` and its arrays: positions, each polygon's
    first loop and loop count, and each loop's vertex."""
    nv, nl, npoly = len(me.vertices), len(me.loops), len(me.polygons)
    co = array.array("f", [0.0]) * (3 * nv)
    starts = array.array("I", [0]) * npoly
    loops = array.array("I", [0]) * nl
    me.vertices.foreach_get("co", co)
    me.polygons.foreach_get("loop_start", starts)
    me.loops.foreach_get("vertex_index", loops)
    return nv, npoly, nl, (co, starts, polygon_sizes(me), loops)


def write_base_bin(path, nv, npoly, nl, arrays):
    with open(path, "wb") as fh:
        fh.write(b"RELICMSH")
        fh.write(struct.pack("<III", nv, npoly, nl))
        for a in arrays:
            if sys.byteorder != "little":
                a.byteswap()
            fh.write(a.tobytes())


def other_meshes(out_dir, mesh_ob, dg):
    """Every other mesh object: its name, counts and relic's tags. The result object (tagged by
    `relic blender open`, else named after the mesh + "_result") is written to result.bin as
    Blender evaluates it, in its own object space."""
    out = []
    dumped = False
    for o in bpy.data.objects:
        if o.type != "MESH" or o == mesh_ob:
            continue
        ev = o.evaluated_get(dg)
        me = ev.to_mesh()
        totals = polygon_sizes(me)
        tags = {k: str(o[k]) for k in ("relic_result", "relic_posed", "relic_revision", "relic_message",
                                       "relic_recon") if k in o}
        rec = {"name": o.name, "vertices": len(me.vertices),
               "triangles": int(sum(max(t - 2, 0) for t in totals)),
               "same_matrix": m4(o.matrix_world) == m4(mesh_ob.matrix_world),
               "modifiers": ["%s (%s)" % (m.name, m.type) for m in o.modifiers],
               "tags": tags, "result_file": None}
        if not dumped and ("relic_result" in tags or o.name == mesh_ob.name + "_result"):
            nv, npoly, nl, arrays = mesh_arrays(me)
            write_base_bin(os.path.join(out_dir, "result.bin"), nv, npoly, nl, arrays)
            rec["result_file"] = "result.bin"
            dumped = True
        ev.to_mesh_clear()
        out.append(rec)
    return out


def finish_export(out_dir, arm_ob, mesh_ob, modrec, groups, in_groups, nv, npoly, bone_names,
                  source, found, ignored, warnings):
    # The rig, as the oracle's rig.json records it.
    edit = edit_rolls(arm_ob, warnings)
    bpy.context.view_layer.update()
    dg = bpy.context.evaluated_depsgraph_get()
    bones = []
    for i, b in enumerate(arm_ob.data.bones):
        h, t, roll = edit[b.name]
        bones.append({
            "index": i, "name": b.name, "parent": b.parent.name if b.parent else None,
            "children": [c.name for c in b.children],
            "head_local": vl(b.head_local), "tail_local": vl(b.tail_local), "roll": roll,
            "matrix_local": m4(b.matrix_local),
            "use_connect": bool(b.use_connect), "use_inherit_rotation": bool(b.use_inherit_rotation),
            "inherit_scale": b.inherit_scale, "use_local_location": bool(b.use_local_location),
            "use_deform": bool(b.use_deform), "length": float(b.length),
            "edit_head": h, "edit_tail": t,
            "use_envelope_multiply": bool(b.use_envelope_multiply),
            # B-bones are reported above and deformed as plain bones.
            "bbone_segments": 1,
        })
    rig = {
        "format": FORMAT, "case": os.path.basename(bpy.data.filepath), "stage": "A",
        "units": "1 Blender unit = 1 mm",
        "matrix_convention": "row-major M[row][col], column vectors (p' = M @ p), translation in column 3",
        "armature_object": xform(arm_ob, arm_ob.evaluated_get(dg)),
        "mesh_object": xform(mesh_ob, mesh_ob.evaluated_get(dg)),
        "armature_modifier": modrec,
        "pose_position": arm_ob.data.pose_position,
        "pose_bone_order": [pb.name for pb in arm_ob.pose.bones],
        "bones": bones,
    }
    write_json(os.path.join(out_dir, "rig.json"), rig, indent=1)
    write_json(os.path.join(out_dir, "weights.json"), {
        "format": FORMAT, "vertex_count": nv,
        "note": "weights exactly as stored by Blender (float32), not normalized",
        "vertices_in_any_group": in_groups, "groups": groups})
    others = other_meshes(out_dir, mesh_ob, dg)
    used, available, steps = pose_steps(arm_ob, source, warnings)
    write_json(os.path.join(out_dir, "steps.json"), {"format": FORMAT, "case": rig["case"], "steps": steps},
               indent=1)
    report = {
        "blender_version": bpy.app.version_string,
        "found": found, "armature": arm_ob.name, "mesh": mesh_ob.name,
        "vertices": nv, "polygons": npoly, "bones": bone_names,
        "vertex_groups": [g["name"] for g in groups], "vertices_in_any_group": in_groups,
        "steps_source": used, "steps_available": available,
        "ignored": ignored, "warnings": warnings, "other_meshes": others, "error": None}
    write_json(os.path.join(out_dir, "report.json"), report, indent=1)
    return report


def main():
    out_dir = args()[0]
    try:
        run()
    except Fail as e:
        write_json(os.path.join(out_dir, "report.json"), {"error": str(e)})


if __name__ == "__main__":
    main()
