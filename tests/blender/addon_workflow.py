# Test helper: install and enable the relic add-on, then drive a restoration through its
# operators on a scene built from a case folder (the rib), writing Blender's evaluated mesh of
# every state it recorded or checked out.
#
#   blender -b --factory-startup --python-exit-code 1 --python addon_workflow.py -- \
#       ZIP RELIC REPO OUT_DIR CASE_DIR MODE
#   python -c '...' (bpy as a module: the same arguments after "--")
#
# MODE "full": init, three pose steps, a sculpt commit, checkout of the first step and of HEAD,
# verify, diff, and a bad relic path shown as an error. MODE "basic": init and one pose step.
# OUT_DIR/manifest.json lists {"label", "file", "message"}: the evaluated mesh `file` must have
# the result hash of the commit with that message (or of HEAD when "message" is null).
# Any failure raises, so the process exits non-zero.

import json
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import build_scene  # noqa: E402  (the scene helpers)


def install(zip_path):
    if bpy.app.version >= (4, 2, 0):
        bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
        module = "bl_ext.user_default.relic"
    else:
        bpy.ops.preferences.addon_install(filepath=zip_path)
        bpy.ops.preferences.addon_enable(module="relic")
        module = "relic"
    assert module in bpy.context.preferences.addons, "the add-on is not enabled: %s" % module
    assert hasattr(bpy.ops, "relic") and hasattr(bpy.types.Scene, "relic")
    return bpy.context.preferences.addons[module].preferences


def ok(result):
    assert result == {"FINISHED"}, result


def main():
    a = sys.argv[sys.argv.index("--") + 1:]
    zip_path, relic_exe, repo, out, case, mode = a[:6]
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    prefs = install(zip_path)
    prefs.relic_path = relic_exe
    scene = bpy.context.scene
    rig = json.load(open(os.path.join(case, "rig.json")))
    weights = json.load(open(os.path.join(case, "weights.json")))
    steps = [s for s in json.load(open(os.path.join(case, "steps.json")))["steps"] if s["index"] >= 1]
    verts, faces = build_scene.read_obj(os.path.join(case, "base.obj"))
    me = bpy.data.meshes.new("specimen")
    me.from_pydata(verts, [], faces)
    me.update()
    mesh = bpy.data.objects.new(rig["mesh_object"]["name"], me)
    scene.collection.objects.link(mesh)
    build_scene.set_xform(mesh, rig["mesh_object"])
    arm = build_scene.build_armature(rig["armature_object"]["name"], rig, steps[0]["pose"])
    for g in sorted(weights["groups"], key=lambda g: g["index"]):
        vg = mesh.vertex_groups.new(name=g["name"])
        for (v, w) in g["weights"]:
            vg.add([v], w, "REPLACE")
    mod = mesh.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    build_scene.activate(mesh)
    scene.relic.repository = repo
    manifest = []

    def snapshot(label, ob, message):
        path = os.path.join(out, label + ".obj")
        bpy.context.view_layer.update()
        build_scene.write_obj(path, build_scene.evaluated(ob), [tuple(p.vertices) for p in ob.data.polygons])
        manifest.append({"label": label, "file": path, "message": message})

    ok(bpy.ops.relic.init())
    assert bpy.context.view_layer.objects.active == mesh
    snapshot("init", mesh, "vertex groups of %s" % mesh.name)
    n_steps = 3 if mode == "full" else 1
    for k in range(n_steps):
        build_scene.set_pose(arm, steps[k]["pose"])
        ok(bpy.ops.relic.record_pose(message=steps[k]["name"]))
        snapshot("pose_%d" % (k + 1), mesh, steps[k]["name"])
    log = scene.relic.log
    assert [i.message for i in log][:n_steps] == [s["name"] for s in reversed(steps[:n_steps])], list(log)
    if mode == "full":
        # A sculpt: the base vertices moved, as sculpting under an Armature modifier does.
        for v in list(me.vertices)[:40]:
            v.co.z += 0.05
        ok(bpy.ops.relic.commit_mesh(message="sculpt the rim", kind="sculpt"))
        snapshot("sculpt", mesh, "sculpt the rim")
        first = next(i.commit for i in log if i.message == steps[0]["name"])
        ok(bpy.ops.relic.checkout(revision=first))
        assert "%s_result" % mesh.name not in bpy.data.objects, "no result object for a pose step"
        snapshot("checkout_first", mesh, steps[0]["name"])
        ok(bpy.ops.relic.checkout(revision="HEAD"))
        result = bpy.data.objects["%s_result" % mesh.name]
        snapshot("checkout_head_result", result, None)
        snapshot("checkout_head_posed", mesh, steps[n_steps - 1]["name"])
        ok(bpy.ops.relic.verify())
        # Every line of `relic verify --all`, not only the last: one per commit, then the summary.
        shown = bpy.data.texts["relic output"].as_string().strip().splitlines()
        assert len(shown) == len(log) + 1, shown
        assert all(l.startswith("ok") for l in shown[:-1]) and "verified" in shown[-1], shown
        ok(bpy.ops.relic.diff(revision="HEAD~1"))
        diff = bpy.data.objects["%s_diff" % mesh.name]
        assert "relic_diff" in diff.data.color_attributes
        assert len(log) == 4 + n_steps, [i.message for i in log]
        # Errors reach the report area (an operator called from Python raises them).
        prefs.relic_path = "/nonexistent/relic"
        try:
            bpy.ops.relic.verify()
        except RuntimeError as e:
            assert "cannot run /nonexistent/relic" in str(e), e
        else:
            raise AssertionError("a missing relic program was not reported")
        prefs.relic_path = relic_exe
        try:
            bpy.ops.relic.checkout(revision="no-such-revision")
        except RuntimeError as e:
            assert "no-such-revision" in str(e), e
        else:
            raise AssertionError("a bad revision was not reported")
    with open(os.path.join(out, "manifest.json"), "w", encoding="utf-8") as fh:
        json.dump({"blender": bpy.app.version_string, "log": [i.commit for i in log], "meshes": manifest}, fh,
                  indent=1)
    print("relic-addon-workflow: %s, %d meshes checked by the caller" % (bpy.app.version_string, len(manifest)))


try:
    main()
except BaseException:
    import traceback
    traceback.print_exc()
    sys.stdout.flush()
    os._exit(1)
