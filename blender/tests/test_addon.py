"""Headless test of the volskin add-on (ctest blender_test):
  blender -b --factory-startup --python-exit-code 1 --python blender/tests/test_addon.py -- DATA_DIR WORKDIR [FIGURE.png]

Installs the add-on from a zip, imports the Khronos Fox from glTF, exports it to FBX with Blender's
exporter, starts a new scene, imports that FBX, bakes every action through the add-on with each
output, then reads Blender's evaluated mesh (depsgraph) back per frame:
- Mesh Cache: its welded volume is V0 (the rest volume) within 1e-6 (float32 PC2);
- corrective shape keys (before the Armature modifier, keyed per action): every vertex within twice
  the morph tolerance (--tolerance 1e-4 of the diagonal) of the Mesh Cache's frame, the bound of
  volskin's glTF morph-target replay test (tests/bake_gltf_test.cpp), and the welded volume within
  the morph tolerance, 1e-4, of V0 (that test allows 1e-3).
VOLSKIN_TEST_QUICK=1: every 4th frame. The figures of docs/python.md: blender/make_figures.py."""
import json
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
baked = time.perf_counter()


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
diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
worst, worst_lbs, frames = 0.0, 0.0, 0
scene = bpy.context.scene
cache = obj.modifiers[volskin_addon.MODIFIER]
exact = {}  # (action, frame): the Mesh Cache's evaluated positions
for action in actions:
    armature.animation_data.action = action
    start, end = int(action.frame_range[0]), int(action.frame_range[1])
    for f in range(start, end + 1, step):
        scene.frame_set(f)
        cache.show_viewport = True
        depsgraph = bpy.context.evaluated_depsgraph_get()
        corrected, _ = volskin_addon.evaluated_positions(obj, depsgraph)
        exact[action.name, f] = corrected
        worst = max(worst, abs(welded_volume(corrected, triangles, weld) / v0 - 1))
        cache.show_viewport = False
        depsgraph = bpy.context.evaluated_depsgraph_get()
        lbs, _ = volskin_addon.evaluated_positions(obj, depsgraph)
        worst_lbs = max(worst_lbs, abs(welded_volume(lbs, triangles, weld) / v0 - 1))
        cache.show_viewport = True
        frames += 1
print(f"volskin test: {frames} frames of {len(actions)} actions read back: LBS volume error up to {worst_lbs:.3e}, "
      f"Mesh Cache (corrected) up to {worst:.3e}; bake {baked - started:.1f} s, total {time.perf_counter() - started:.1f} s")
assert worst_lbs > 1e-3, worst_lbs  # the test would not notice a cache that plays LBS
assert worst <= 1e-6, worst

# The same actions as corrective shape keys: they replace the Mesh Cache.
tolerance = 1e-4
settings.output = "SHAPE_KEYS"
settings.tolerance = tolerance
shaped = time.perf_counter()
result = bpy.ops.volskin.bake(frame_step=step)
assert result == {"FINISHED"}, result
assert volskin_addon.MODIFIER not in obj.modifiers
keys = obj.data.shape_keys
names = [k.name for k in keys.key_blocks if k.name.startswith(volskin_addon.KEY_PREFIX)]
with open(os.path.join(settings.directory, "volskin_report.json")) as f:
    summary = json.load(f)
assert summary["output"] == "SHAPE_KEYS" and summary["shape_keys"]["count"] == len(names) > 0, summary["shape_keys"]
assert summary["shape_keys"]["met_tolerance"], summary["shape_keys"]
with open(os.path.join(settings.directory, "volskin_frames.csv")) as f:
    rows = f.read().splitlines()[1:]
assert len(rows) == len(summary["zones"]["names"]) * sum(a["frames"] for a in summary["actions"].values()), len(rows)
assert scene.volskin.last_report.count("\n") >= len(actions)
print(f"volskin test: {len(names)} shape keys, compressed to {summary['shape_keys']['max_error']:.2e} of the diagonal; "
      f"bake {time.perf_counter() - shaped:.1f} s")
worst_keys, worst_position = 0.0, 0.0
for action in actions:
    armature.animation_data.action = action
    start, end = int(action.frame_range[0]), int(action.frame_range[1])
    for f in range(start, end + 1, step):
        scene.frame_set(f)  # the add-on's handler selects the action's shape-key action
        assert keys.animation_data.action.name == action.name + volskin_addon.ACTION_SUFFIX
        depsgraph = bpy.context.evaluated_depsgraph_get()
        corrected, _ = volskin_addon.evaluated_positions(obj, depsgraph)
        worst_keys = max(worst_keys, abs(welded_volume(corrected, triangles, weld) / v0 - 1))
        worst_position = max(worst_position, float(np.linalg.norm(corrected - exact[action.name, f], axis=1).max()) / diagonal)
print(f"volskin test: shape keys read back: volume error up to {worst_keys:.3e}, vertices up to "
      f"{worst_position:.2e} of the diagonal from the Mesh Cache; total {time.perf_counter() - started:.1f} s")
assert worst_position <= 2 * tolerance, worst_position
assert worst_keys <= tolerance, worst_keys
