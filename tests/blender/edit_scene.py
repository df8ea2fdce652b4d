# Test helper: change a .blend that `relic blender open` wrote, as a user would in Blender, and
# save it under another name.
#
#   blender -b --factory-startup IN.blend --python-exit-code 1 --python edit_scene.py -- \
#       OUT.blend MODE [BONE]
#
# MODE: change-last (move BONE 0.5 along X in the last keyframe of the steps action, which is
# also the Pose Library), change-3 (the same in the keyframe of frame 3), append (a new keyframe after the last, BONE moved 0.5 along X, with a
# pose marker and a timeline marker "moved in Blender"), add-bone (a new bone BONE with no
# vertex group).

import os
import sys

import bpy


def curve(act, bone, prop, index):
    path = 'pose.bones["%s"].%s' % (bone, prop)
    for fc in act.fcurves:
        if fc.data_path == path and fc.array_index == index:
            return fc
    raise SystemExit("no F-curve %s[%d]" % (path, index))


def main():
    a = sys.argv[sys.argv.index("--") + 1:]
    out, mode = os.path.abspath(a[0]), a[1]
    bone = a[2] if len(a) > 2 else ""
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    act = arm.animation_data.action if arm.animation_data else None
    if mode in ("change-last", "change-3"):
        fc = curve(act, bone, "location", 0)
        if mode == "change-last":
            key = max(fc.keyframe_points, key=lambda k: k.co[0])
        else:
            key = next(k for k in fc.keyframe_points if k.co[0] == 3.0)
        key.co[1] += 0.5
        fc.update()
    elif mode == "append":
        scene = bpy.context.scene
        frame = int(max(k.co[0] for fc in act.fcurves for k in fc.keyframe_points)) + 1
        scene.frame_set(frame - 1)
        pb = arm.pose.bones[bone]
        pb.location = (pb.location[0] + 0.5, pb.location[1], pb.location[2])
        for b in arm.pose.bones:
            for p in ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale"):
                b.keyframe_insert(data_path=p, frame=frame, group=b.name)
        for fc in act.fcurves:
            for kp in fc.keyframe_points:
                kp.interpolation = "CONSTANT"
        act.pose_markers.new("moved in Blender").frame = frame
        scene.timeline_markers.new("moved in Blender", frame=frame)
        scene.frame_end = frame
    elif mode == "add-bone":
        for o in bpy.context.view_layer.objects:
            o.select_set(False)
        bpy.context.view_layer.objects.active = arm
        arm.select_set(True)
        bpy.ops.object.mode_set(mode="EDIT")
        eb = arm.data.edit_bones.new(bone)
        eb.head, eb.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 5.0)
        bpy.ops.object.mode_set(mode="OBJECT")
    else:
        raise SystemExit("unknown mode %r" % mode)
    bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, compress=False)


main()
