"""Headless test of the volskin add-on (ctest blender_test):
  blender -b --factory-startup --python-exit-code 1 --python blender/tests/test_addon.py -- DATA_DIR WORKDIR [FIGURE.png]

Installs the add-on from a zip, imports the Khronos Fox from glTF, exports it to FBX with Blender's
exporter, starts a new scene, imports that FBX, bakes every action through the add-on, then reads
Blender's evaluated mesh back per frame: its welded volume must be V0 (the rest volume) within 1e-6
(the Mesh Cache replays float32 PC2). VOLSKIN_TEST_QUICK=1: every 4th frame. With FIGURE.png, a
Workbench render of one frame, LBS beside corrected."""
import os
import shutil
import sys
import time
import zipfile

import bpy
import numpy as np

# Debian's Blender 3.4 glTF importer still calls np.bool, which numpy 1.24 removed.
if not hasattr(np, "bool") or np.bool is not bool:
    np.bool = bool

argv = sys.argv[sys.argv.index("--") + 1:]
data, work = argv[0], argv[1]
fox = os.path.join(os.environ.get("VOLSKIN_DATA") or data, "khronos", "Fox.glb")
if not os.path.exists(fox):
    message = f"blender_test: {fox} not found"
    if os.environ.get("VOLSKIN_REQUIRE_DATA") == "1":
        raise SystemExit(message + " (VOLSKIN_REQUIRE_DATA=1)")
    if os.environ.get("VOLSKIN_SKIP_LOG"):
        with open(os.environ["VOLSKIN_SKIP_LOG"], "a") as f:
            f.write(message + "\n")
    print(message + ": skipped")
    raise SystemExit(0)
figure = argv[2] if len(argv) > 2 else None
quick = os.environ.get("VOLSKIN_TEST_QUICK") == "1"
step = 4 if quick else 1
here = os.path.dirname(os.path.abspath(__file__))
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
started = time.perf_counter()

# The add-on, installed from a zip as a user would (into a scripts folder of the test's own).
archive = os.path.join(work, "volskin_addon.zip")
with zipfile.ZipFile(archive, "w") as z:
    source = os.path.join(here, "..", "volskin_addon")
    for name in os.listdir(source):
        if name.endswith(".py"):
            z.write(os.path.join(source, name), os.path.join("volskin_addon", name))
bpy.ops.preferences.addon_install(filepath=archive, overwrite=True)
bpy.ops.preferences.addon_enable(module="volskin_addon")
import volskin_addon  # noqa: E402

assert os.path.dirname(volskin_addon.__file__) != os.path.join(here, "..", "volskin_addon")

# glTF -> FBX (Blender's exporter) -> a new scene -> FBX import.
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=fox)
fbx = os.path.join(work, "fox.fbx")
bpy.ops.export_scene.fbx(filepath=fbx, bake_anim=True, bake_anim_use_all_actions=True, bake_anim_use_nla_strips=False,
                         add_leaf_bones=False)
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.preferences.addon_enable(module="volskin_addon")
bpy.ops.import_scene.fbx(filepath=fbx)
meshes = [o for o in bpy.context.scene.objects if o.type == "MESH" and volskin_addon.armature_of(o)]
assert len(meshes) == 1, [o.name for o in bpy.context.scene.objects]
obj = meshes[0]
armature = volskin_addon.armature_of(obj).object
actions = [a for a in bpy.data.actions if any(fc.data_path.startswith("pose.bones") for fc in a.fcurves)]
assert len(actions) >= 3, [a.name for a in bpy.data.actions]
print("volskin test: FBX rig", obj.name, len(obj.data.vertices), "vertices; actions", [a.name for a in actions])
for o in bpy.context.scene.objects:
    o.select_set(o == obj)
bpy.context.view_layer.objects.active = obj

settings = bpy.context.scene.volskin
settings.directory = os.path.join(work, "caches")
settings.all_actions = True
result = bpy.ops.volskin.bake(frame_step=step)
assert result == {"FINISHED"}, result
assert obj.modifiers[-1].type == "MESH_CACHE"


def welded_volume(positions, triangles, weld):
    welded = np.zeros((weld.max() + 1, 3))
    welded[weld] = positions
    welded -= welded.mean(axis=0)
    a, b, c = (welded[weld[triangles[:, k]]] for k in range(3))
    return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c)))) / 6.0


# Weld by identical rest position (the FBX mesh is split along seams, like the glTF).
rest, triangles, _, _ = volskin_addon.rest_arrays(obj, armature)
_, weld = np.unique(rest, axis=0, return_inverse=True)
weld = weld.reshape(-1)
v0 = welded_volume(rest, triangles, weld)
worst, worst_lbs, frames = 0.0, 0.0, 0
scene = bpy.context.scene
cache = obj.modifiers[volskin_addon.MODIFIER]
for action in actions:
    armature.animation_data.action = action
    start, end = int(action.frame_range[0]), int(action.frame_range[1])
    for f in range(start, end + 1, step):
        scene.frame_set(f)
        cache.show_viewport = True
        depsgraph = bpy.context.evaluated_depsgraph_get()
        corrected, _ = volskin_addon.evaluated_positions(obj, depsgraph)
        worst = max(worst, abs(welded_volume(corrected, triangles, weld) / v0 - 1))
        cache.show_viewport = False
        depsgraph = bpy.context.evaluated_depsgraph_get()
        lbs, _ = volskin_addon.evaluated_positions(obj, depsgraph)
        worst_lbs = max(worst_lbs, abs(welded_volume(lbs, triangles, weld) / v0 - 1))
        cache.show_viewport = True
        frames += 1
print(f"volskin test: {frames} frames of {len(actions)} actions read back: LBS volume error up to {worst_lbs:.3e}, "
      f"Mesh Cache (corrected) up to {worst:.3e}; {time.perf_counter() - started:.1f} s")
assert worst_lbs > 1e-3, worst_lbs  # the test would not notice a cache that plays LBS
assert worst <= 1e-6, worst

if figure:
    # One frame of the last action near its largest loss: LBS (cache off) beside corrected.
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "SINGLE"
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    scene.render.film_transparent = False
    cam_data = bpy.data.cameras.new("camera")
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    run = next((a for a in actions if "Run" in a.name), actions[-1])
    armature.animation_data.action = run
    import json
    with open(os.path.join(settings.directory, "volskin_report.json")) as f:
        curve = json.load(f)["actions"][run.name]["curve"]
    worst_frame = min(curve, key=lambda c: c["lbs"] / c["rest"])
    print(f"volskin test: figure at {run.name} frame {worst_frame['frame']}: "
          f"LBS volume {100 * (worst_frame['lbs'] / worst_frame['rest'] - 1):+.2f} %")
    scene.frame_set(worst_frame["frame"])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    points, _ = volskin_addon.evaluated_positions(obj, depsgraph)
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    size = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    from mathutils import Vector
    cam.location = Vector(centre) + Vector((size * 1.1, -size * 1.1, size * 0.4))
    cam.rotation_euler = (Vector(centre) - cam.location).to_track_quat("-Z", "Y").to_euler()
    images = []
    for on in (False, True):
        cache.show_render = on
        path = os.path.join(work, f"render_{int(on)}.png")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(path)
        px = np.array(img.pixels[:]).reshape(img.size[1], img.size[0], 4)
        images.append(px)
    both = np.concatenate(images, axis=1)
    out = bpy.data.images.new("figure", both.shape[1], both.shape[0], alpha=True)
    out.pixels = both.reshape(-1)
    out.filepath_raw = figure
    out.file_format = "PNG"
    out.save()
    print("volskin test: wrote", figure)
