# Benchmark helper: Blender's own evaluation of every keyed step of a .blend's armature action
# (frame_set + the depsgraph's evaluated mesh, read out as float32), as relic blender import
# reads them. Prints the time it took.
#
#   blender -b SCENE.blend --python-exit-code 1 --python blender_eval_steps.py -- MESH

import array
import sys
import time

import bpy

name = sys.argv[sys.argv.index("--") + 1]
t0 = time.time()
scene = bpy.context.scene
ob = bpy.data.objects[name]
arm = next(m.object for m in ob.modifiers if m.type == "ARMATURE")
frames = sorted({int(k.co[0]) for fc in arm.animation_data.action.fcurves for k in fc.keyframe_points})
for f in frames:
    scene.frame_set(f)
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    co = array.array("f", [0.0]) * (3 * len(me.vertices))
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
print("relic-bench: Blender evaluated %d steps of %d vertices in %.2f s" % (len(frames), len(co) // 3, time.time() - t0))
