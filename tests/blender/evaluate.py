# Test helper: Blender's own evaluation of a .blend (e.g. one `relic blender open` wrote).
#
#   blender -b --factory-startup SCENE.blend --python-exit-code 1 --python evaluate.py -- OUT_DIR MESH
#
# Writes OUT_DIR/current.obj (MESH evaluated through the depsgraph as the file opens, mesh-object
# local space, float32 values), OUT_DIR/frame_XX.obj for every frame of the scene's range, and
# OUT_DIR/info.json (objects, colour attributes, markers, the Pose Library).

import array
import json
import os
import sys

import bpy


def evaluated(ob):
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    me = ev.to_mesh()
    co = array.array("f", [0.0]) * (3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    faces = [tuple(p.vertices) for p in me.polygons]
    ev.to_mesh_clear()
    return co, faces


def write_obj(path, co, faces):
    with open(path, "w", encoding="ascii") as fh:
        for i in range(len(co) // 3):
            fh.write("v %r %r %r\n" % (co[3 * i], co[3 * i + 1], co[3 * i + 2]))
        for f in faces:
            fh.write("f " + " ".join(str(v + 1) for v in f) + "\n")


def main():
    a = sys.argv[sys.argv.index("--") + 1:]
    out, name = a[0], a[1]
    os.makedirs(out, exist_ok=True)
    scene = bpy.context.scene
    ob = bpy.data.objects[name]
    write_obj(os.path.join(out, "current.obj"), *evaluated(ob))
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        write_obj(os.path.join(out, "frame_%02d.obj" % f), *evaluated(ob))
    arm = next((m.object for m in ob.modifiers if m.type == "ARMATURE"), None)
    info = {
        "blender": list(bpy.app.version),
        "objects": sorted(o.name for o in bpy.data.objects),
        "types": {o.name: o.type for o in bpy.data.objects},
        "color_attributes": {o.name: sorted(c.name for c in o.data.color_attributes)
                             for o in bpy.data.objects if o.type == "MESH"},
        "vertex_groups": [g.name for g in ob.vertex_groups],
        "armature": arm.name if arm else None,
        "bones": [b.name for b in arm.data.bones] if arm else [],
        "timeline_markers": [m.name for m in sorted(scene.timeline_markers, key=lambda m: m.frame)],
        "pose_library": (arm.pose_library.name if getattr(arm, "pose_library", None) else None) if arm else None,
        "pose_markers": ([m.name for m in sorted(arm.animation_data.action.pose_markers, key=lambda m: m.frame)]
                         if arm and arm.animation_data and arm.animation_data.action else []),
        "frames": [scene.frame_start, scene.frame_end],
        "vertices": {o.name: len(o.data.vertices) for o in bpy.data.objects if o.type == "MESH"},
    }
    with open(os.path.join(out, "info.json"), "w", encoding="utf-8") as fh:
        json.dump(info, fh, indent=1)


main()
