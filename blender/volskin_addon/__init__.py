"""volskin for Blender: bakes the volume correction of an armature-deformed mesh, per action.

Blender's own deformation (the evaluated mesh, whatever the rig was imported from) is read back
frame by frame, corrected by the volskin Python module (its posed positions in, corrected positions
out) and written either as PC2 point caches replayed by a Mesh Cache modifier (exact, float32) or
as corrective shape keys, applied before the Armature modifier, whose values are keyed per action
(compressed into few keys as volskin's glTF morph targets are). See docs/python.md in the volskin
sources.
"""
bl_info = {
    "name": "volskin",
    "author": "volskin",
    "version": (0, 2, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > volskin",
    "description": "Restore the volume that linear blend skinning loses: bake a Mesh Cache or corrective shape keys per action",
    "category": "Animation",
}

import csv
import json
import os
import struct
import sys

import bpy
from bpy.app.handlers import persistent

MODIFIER = "volskin"
KEY_PREFIX = "volskin."      # the corrective shape keys: volskin.00, volskin.01, ...
ACTION_SUFFIX = ".volskin"   # the shape-key action of armature action A: "A.volskin"


def _import_volskin():
    """The volskin module: importable as is, or from the add-on's preference / VOLSKIN_PYTHON_PATH."""
    paths = [os.environ.get("VOLSKIN_PYTHON_PATH", "")]
    prefs = bpy.context.preferences.addons.get(__name__)
    if prefs is not None:
        paths.insert(0, bpy.path.abspath(prefs.preferences.module_path))
    for p in paths:
        if p and p not in sys.path and os.path.isdir(p):
            sys.path.append(p)
    import volskin
    return volskin


def armature_of(obj):
    for m in obj.modifiers:
        if m.type == "ARMATURE" and m.object is not None:
            return m
    return None


def rest_arrays(obj, armature):
    """World-space rest positions, triangles and the bone weights of every vertex, as the Armature
    modifier blends them: every vertex group of a deforming bone (normalised by volskin); a vertex
    with none stays in place, which the extra joint len(bones) (identity, see skin_matrices) gives."""
    import numpy as np
    mesh = obj.data
    n = len(mesh.vertices)
    co = np.empty(n * 3)
    mesh.vertices.foreach_get("co", co)
    world = np.array(obj.matrix_world)
    rest = co.reshape(n, 3) @ world[:3, :3].T + world[:3, 3]
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    bones = {b.name: i for i, b in enumerate(armature.data.bones) if b.use_deform}
    group_bone = {g.index: bones.get(g.name, -1) for g in obj.vertex_groups}
    influences = []
    for v in mesh.vertices:
        pairs = sorted(((g.weight, group_bone.get(g.group, -1)) for g in v.groups
                        if group_bone.get(g.group, -1) >= 0 and g.weight > 0), reverse=True)
        influences.append(pairs or [(1.0, len(armature.data.bones))])
    width = max(len(p) for p in influences)
    joints = np.zeros((n, width), dtype=np.int64)
    weights = np.zeros((n, width))
    for i, pairs in enumerate(influences):
        for k, (w, b) in enumerate(pairs):
            joints[i, k], weights[i, k] = b, w
    return rest, tris.reshape(-1, 3), joints, weights


def skin_matrices(obj, armature):
    """Per bone, the world-space map from the rest shape to the current pose, as the Armature
    modifier applies it (armature world · pose · bone rest⁻¹ · armature world⁻¹), then the identity
    of unweighted vertices: (k + 1, 4, 4)."""
    import numpy as np
    aw = armature.matrix_world
    inv = aw.inverted()
    bones = [np.array(aw @ pb.matrix @ pb.bone.matrix_local.inverted() @ inv) for pb in
             (armature.pose.bones[b.name] for b in armature.data.bones)]
    return np.array(bones + [np.eye(4)])


def evaluated_positions(obj, depsgraph):
    """World-space positions of the evaluated (deformed) mesh, and the object's world matrix."""
    import numpy as np
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    world = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3], world


def write_pc2(path, frames, start, step=1):
    import numpy as np
    data = np.ascontiguousarray(frames, dtype="<f4")
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, data.shape[1], float(start), float(step), data.shape[0]))
        f.write(data.tobytes())
    os.replace(tmp, path)


def volskin_options(settings):
    options = {"method": settings.method, "strength": settings.strength, "contact": settings.contact,
               "contact_scope": "frame", "gamma_smooth": settings.gamma_smooth}
    if settings.segment != "none":
        options["segment"] = settings.segment
    return options


def remove_shape_keys(obj):
    """Removes the add-on's corrective shape keys of obj and their actions (the user's keys stay)."""
    keys = obj.data.shape_keys
    if keys is None:
        return
    if keys.animation_data is not None:
        keys.animation_data.action = None
    for name in json.loads(obj.get("volskin_shape_actions", "{}")).values():
        action = bpy.data.actions.get(name)
        if action is not None:
            bpy.data.actions.remove(action)
    for key in [k for k in keys.key_blocks if k.name.startswith(KEY_PREFIX)]:
        obj.shape_key_remove(key)
    keys = obj.data.shape_keys
    if keys is not None and len(keys.key_blocks) == 1 and keys.key_blocks[0].name == "Basis" and not obj.get("volskin_had_keys"):
        obj.shape_key_remove(keys.key_blocks[0])  # the Basis the add-on made
    for prop in ("volskin_shape_actions", "volskin_had_keys"):
        if prop in obj:
            del obj[prop]


def remove_mesh_cache(obj):
    cache = obj.modifiers.get(MODIFIER)
    if cache is not None:
        obj.modifiers.remove(cache)
    if "volskin_caches" in obj:
        del obj["volskin_caches"]


def write_shape_keys(obj, compressed, spans, world):
    """The compressed corrections as shape keys volskin.NN (rest-space deltas, object space, before
    every modifier) and, per armature action, a shape-key action A.volskin keying their values on
    every baked frame (linear in between)."""
    import numpy as np
    targets, weights = compressed["targets"], compressed["weights"]
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    else:
        obj["volskin_had_keys"] = True
    keys = obj.data.shape_keys
    basis = keys.reference_key
    n = len(obj.data.vertices)
    base = np.empty(3 * n, dtype=np.float32)
    basis.data.foreach_get("co", base)
    to_object = np.linalg.inv(world[:3, :3])  # world-space rest deltas → object space
    names = []
    for k in range(targets.shape[0]):
        key = obj.shape_key_add(name=f"{KEY_PREFIX}{k:02d}", from_mix=False)
        key.relative_key = basis
        key.slider_min, key.slider_max = -1.0, 1.0
        key.value = 0.0
        delta = targets[k].astype(np.float64) @ to_object.T
        key.data.foreach_set("co", (base.astype(np.float64) + delta.reshape(-1)).astype(np.float32))
        names.append(key.name)
    actions = {}
    if keys.animation_data is None:
        keys.animation_data_create()
    for (action, frames), w in zip(spans, weights):
        shape_action = bpy.data.actions.new(action.name + ACTION_SUFFIX)
        shape_action.id_root = "KEY"
        for k, name in enumerate(names):
            fc = shape_action.fcurves.new(f'key_blocks["{name}"].value', action_group="volskin")
            fc.keyframe_points.add(len(frames))
            fc.keyframe_points.foreach_set("co", np.column_stack([frames, w[:, k]]).astype(np.float32).reshape(-1))
            for kp in fc.keyframe_points:
                kp.interpolation = "LINEAR"
            fc.update()
        actions[action.name] = shape_action.name
    obj["volskin_shape_actions"] = json.dumps(actions)
    return names


def report_lines(summary):
    """The panel's report, short lines: zones, each action's volumes, the shape keys, the warnings
    (the files hold everything)."""
    zones = summary["zones"]["names"]
    if len(zones) == 1:
        lines = [f"1 zone: {zones[0]}"]
    else:
        lines = [f"{len(zones)} zones:"] + ["   " + ", ".join(zones[i:i + 3]) for i in range(0, len(zones), 3)]
    for name, a in summary["actions"].items():
        lines.append(f"{name.split('|')[-1]}: {a['frames']} frames")  # FBX actions are "Armature|Action"
        lines.append(f"   LBS {100 * a['lbs_volume_min']:+.2f} … {100 * a['lbs_volume_max']:+.2f} %")
        lines.append(f"   corrected: error {a['corrected_error_max']:.1e}")
    keys = summary.get("shape_keys")
    if keys:
        lines.append(f"{keys['count']} shape keys, error {keys['max_error']:.1e}"
                     + ("" if keys["met_tolerance"] else " > tolerance"))
    lines += [f"warning: {w}" for w in summary["warnings"]]
    return lines


def write_report(directory, summary):
    """volskin_report.json (everything) and volskin_frames.csv (one row per action, frame and zone)."""
    with open(os.path.join(directory, "volskin_report.json"), "w") as f:
        json.dump(summary, f, indent=1)
    with open(os.path.join(directory, "volskin_frames.csv"), "w", newline="") as f:
        out = csv.writer(f)
        out.writerow(["action", "frame", "zone", "rest_volume", "lbs_volume", "corrected_volume", "lbs_change",
                      "corrected_error"])
        names, rest = summary["zones"]["names"], summary["zones"]["rest"]
        for action, a in summary["actions"].items():
            for c in a["curve"]:
                for z, name in enumerate(names):
                    lbs, corrected = c["zones_lbs"][z], c["zones_corrected"][z]
                    out.writerow([action, c["frame"], name, repr(rest[z]), repr(lbs), repr(corrected),
                                  repr(lbs / rest[z] - 1), repr(corrected / rest[z] - 1)])


def bake(context, obj, actions, directory, settings, report=print, frame_step=1):
    """Bakes `actions` of obj's armature: PC2 files in `directory` and a Mesh Cache modifier
    (settings.output == "MESH_CACHE"), or corrective shape keys keyed per action ("SHAPE_KEYS").
    Returns the report dict (also written as volskin_report.json and volskin_frames.csv)."""
    import numpy as np
    volskin = _import_volskin()
    modifier = armature_of(obj)
    if modifier is None:
        raise RuntimeError(f"{obj.name}: no Armature modifier with an armature object")
    armature = modifier.object
    shape_keys = settings.output == "SHAPE_KEYS"
    # Blender's own deformation without a previous result of the add-on.
    remove_mesh_cache(obj)
    remove_shape_keys(obj)
    rest, tris, joints, weights = rest_arrays(obj, armature)
    character = volskin.Character.from_arrays(rest, tris, joints, weights, name=obj.name,
                                              joint_names=[b.name for b in armature.data.bones] + ["(no bone)"],
                                              **volskin_options(settings))
    joint_count = character.joint_count()
    os.makedirs(directory, exist_ok=True)
    scene = context.scene
    wm = context.window_manager
    saved_action = armature.animation_data.action if armature.animation_data else None
    saved_frame = scene.frame_current
    if armature.animation_data is None:
        armature.animation_data_create()
    spans = [(a, list(range(int(a.frame_range[0]), int(a.frame_range[1]) + 1, frame_step))) for a in actions]
    total = sum(len(frames) for _, frames in spans)
    recorder = volskin.CorrectiveTargets(character, total) if shape_keys else None
    warnings = list(character.warnings)
    if modifier.use_deform_preserve_volume:
        warnings.append(f"{modifier.name}: Preserve Volume (dual quaternions) is on: the corrective shape keys "
                        "assume linear blending" if shape_keys else
                        f"{modifier.name}: Preserve Volume is on: volskin corrects Blender's dual-quaternion result")
    summary = {"object": obj.name, "output": settings.output, "options": volskin_options(settings),
               "warnings": warnings, "zones": None, "actions": {}}
    caches = {}
    done = 0
    world0 = np.array(obj.matrix_world)
    wm.progress_begin(0, max(total, 1))
    try:
        for action, frame_list in spans:
            armature.animation_data.action = action
            frames, curve = [], []
            inverse = None
            for f in frame_list:
                scene.frame_set(f)
                depsgraph = context.evaluated_depsgraph_get()
                posed, world = evaluated_positions(obj, depsgraph)
                corrected = character.correct_positions(posed, joints=[skin_matrices(obj, armature)[:joint_count]])
                volumes = character.volumes()
                if summary["zones"] is None:
                    summary["zones"] = {"names": list(volumes["regions"]), "rest": list(volumes["rest"])}
                curve.append({"frame": f, "rest": sum(volumes["rest"]), "lbs": sum(volumes["before"]),
                              "corrected": sum(volumes["after"]), "zones_lbs": list(volumes["before"]),
                              "zones_corrected": list(volumes["after"])})
                if recorder is not None:
                    recorder.add()
                else:
                    if inverse is None:
                        inverse = np.linalg.inv(world)
                    frames.append(corrected @ inverse[:3, :3].T + inverse[:3, 3])
                done += 1
                wm.progress_update(done)
            entry = {"frames": len(curve)}
            if recorder is None:
                path = os.path.join(directory, f"{bpy.path.clean_name(action.name)}.pc2")
                write_pc2(path, np.array(frames), frame_list[0], frame_step)
                caches[action.name] = {"pc2": path, "start": frame_list[0], "step": frame_step}
                entry["pc2"] = path
            lbs = [c["lbs"] / c["rest"] - 1 for c in curve]
            err = [abs(c["corrected"] / c["rest"] - 1) for c in curve]
            entry.update({"lbs_volume_min": min(lbs), "lbs_volume_max": max(lbs), "corrected_error_max": max(err),
                          "curve": curve})
            summary["actions"][action.name] = entry
            report({"INFO"}, f"{action.name}: {len(curve)} frames, LBS volume {100 * min(lbs):+.2f}% … "
                             f"{100 * max(lbs):+.2f}%, corrected error {max(err):.1e}")
    finally:
        wm.progress_end()
        if saved_action is not None:
            armature.animation_data.action = saved_action
    if recorder is not None:
        compressed = recorder.compress([len(frames) for _, frames in spans], tolerance=settings.tolerance,
                                       max_targets=settings.max_targets)
        names = write_shape_keys(obj, compressed, spans, world0)
        summary["shape_keys"] = {k: compressed[k] for k in ("count", "max_error", "met_tolerance", "tolerance",
                                                            "scale", "near_singular")}
        summary["shape_keys"]["keys"] = names
        summary["shape_keys"]["actions"] = json.loads(obj["volskin_shape_actions"])
        summary["warnings"] += list(compressed["warnings"])
        if not compressed["met_tolerance"]:
            summary["warnings"].append(f"shape keys: {compressed['count']} keys reach {compressed['max_error']:.2e} of the "
                                       f"diagonal, above the tolerance {settings.tolerance:g} (raise Max keys)")
        if compressed["near_singular"]:
            summary["warnings"].append(f"shape keys: {compressed['near_singular']} vertex-frames with a near-singular "
                                       "bone blend were left uncorrected")
        report({"INFO"}, f"{compressed['count']} shape keys, max vertex error {compressed['max_error']:.1e} of the diagonal")
    else:
        obj["volskin_caches"] = json.dumps(caches)
        cache = obj.modifiers.new(MODIFIER, "MESH_CACHE")
        cache.cache_format = "PC2"
        cache.deform_mode = "OVERWRITE"
        cache.play_mode = "SCENE"
        cache.time_mode = "FRAME"
        cache.interpolation = "LINEAR"
        cache.forward_axis, cache.up_axis = "POS_Y", "POS_Z"
        if obj.modifiers[-1].name != MODIFIER:  # last: it overwrites the armature's result
            with context.temp_override(object=obj):
                bpy.ops.object.modifier_move_to_index(modifier=MODIFIER, index=len(obj.modifiers) - 1)
    write_report(directory, summary)
    sync(obj)
    scene.frame_set(saved_frame)
    settings.last_report = "\n".join(report_lines(summary))
    return summary


def sync(obj):
    """Points the Mesh Cache at the PC2 file of the armature's current action, or the corrective
    shape keys at its shape-key action."""
    modifier = armature_of(obj)
    if modifier is None:
        return
    data = modifier.object.animation_data
    current = data.action.name if data and data.action else ""
    cache = obj.modifiers.get(MODIFIER)
    if cache is not None and "volskin_caches" in obj:
        # The Mesh Cache plays sample frame_scale × scene frame − frame_start (the PC2 header's
        # start and rate are not read in Frame mode).
        entry = json.loads(obj["volskin_caches"]).get(current)
        if entry:
            if cache.filepath != entry["pc2"]:
                cache.filepath = entry["pc2"]
            if cache.frame_start != entry["start"] / entry["step"]:
                cache.frame_start = entry["start"] / entry["step"]
            if cache.frame_scale != 1.0 / entry["step"]:
                cache.frame_scale = 1.0 / entry["step"]
        cache.show_viewport = cache.show_render = bool(entry)
    keys = obj.data.shape_keys
    if keys is not None and "volskin_shape_actions" in obj:
        action = bpy.data.actions.get(json.loads(obj["volskin_shape_actions"]).get(current, ""))
        if keys.animation_data is None:
            keys.animation_data_create()
        if keys.animation_data.action != action:
            keys.animation_data.action = action
        if action is None:  # an action not baked: no correction
            for key in keys.key_blocks:
                if key.name.startswith(KEY_PREFIX):
                    key.value = 0.0


@persistent
def _frame_change(scene, depsgraph=None):
    for obj in scene.objects:
        if obj.type == "MESH" and ("volskin_caches" in obj or "volskin_shape_actions" in obj):
            sync(obj)


class VolskinSettings(bpy.types.PropertyGroup):
    output: bpy.props.EnumProperty(name="Output", default="MESH_CACHE", items=[
        ("MESH_CACHE", "Mesh Cache", "PC2 files replayed by a Mesh Cache modifier after the armature: every frame exact"),
        ("SHAPE_KEYS", "Shape keys", "corrective shape keys before the armature, their values keyed per action: "
                                     "compressed as volskin's glTF morph targets")])
    directory: bpy.props.StringProperty(name="Output folder", subtype="DIR_PATH", default="//volskin",
                                        description="PC2 files (Mesh Cache) and the report files")
    all_actions: bpy.props.BoolProperty(name="All actions", default=True,
                                        description="Bake every action (else the armature's active action)")
    method: bpy.props.EnumProperty(name="Method", default="gradient", items=[
        ("gradient", "Gradient", "γ-weighted volume gradient, exact cubic"),
        ("normal", "Normal", "along the vertex normals (organic)"),
        ("axes", "Axes", "three axis steps (rubber)")])
    strength: bpy.props.FloatProperty(name="Strength", default=1.0, min=0.0, max=10.0,
                                      description="Fraction of the LBS volume change restored")
    contact: bpy.props.EnumProperty(name="Contact", default="avoid", items=[
        ("avoid", "Avoid", "lower γ where the skin touches itself"), ("off", "Off", "")])
    segment: bpy.props.EnumProperty(name="Regions", default="none", items=[
        ("none", "Whole body", "one volume per closed component"), ("joints", "Joints", "one zone per articulation"),
        ("bones", "Bones", "regions by dominant bone")])
    gamma_smooth: bpy.props.IntProperty(name="γ smoothing", default=0, min=0, max=1000)
    tolerance: bpy.props.FloatProperty(name="Tolerance", default=1e-4, min=0.0, max=0.1, precision=6, step=0.001,
                                       description="Shape keys: largest vertex error allowed, relative to the "
                                                   "rest shape's bounding-box diagonal (bake --tolerance)")
    max_targets: bpy.props.IntProperty(name="Max keys", default=64, min=0, max=1024,
                                       description="Shape keys: at most this many (bake --max-targets)")
    last_report: bpy.props.StringProperty(name="Report", default="")


class VOLSKIN_OT_bake(bpy.types.Operator):
    """Bake volume correction: correct every frame of the chosen actions into a Mesh Cache or corrective shape keys"""
    bl_idname = "volskin.bake"
    bl_label = "Bake volume correction"
    bl_options = {"REGISTER", "UNDO"}

    frame_step: bpy.props.IntProperty(name="Frame step", default=1, min=1)

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and armature_of(obj) is not None

    def execute(self, context):
        settings = context.scene.volskin
        obj = context.active_object
        armature = armature_of(obj).object
        if settings.all_actions:
            actions = [a for a in bpy.data.actions if any(fc.data_path.startswith("pose.bones") for fc in a.fcurves)]
        else:
            actions = [armature.animation_data.action] if armature.animation_data and armature.animation_data.action else []
        if not actions:
            self.report({"ERROR"}, "no action to bake")
            return {"CANCELLED"}
        try:
            bake(context, obj, actions, bpy.path.abspath(settings.directory), settings, self.report, self.frame_step)
        except Exception as e:  # volskin.Error carries the one-line message of the CLI
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class VOLSKIN_PT_panel(bpy.types.Panel):
    bl_label = "volskin"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "volskin"

    def draw(self, context):
        settings = context.scene.volskin
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        row = layout.row()
        row.use_property_split = False
        row.prop(settings, "output", expand=True)
        for prop in ("directory", "all_actions", "method", "strength", "contact", "segment", "gamma_smooth"):
            layout.prop(settings, prop)
        if settings.output == "SHAPE_KEYS":
            layout.prop(settings, "tolerance")
            layout.prop(settings, "max_targets")
        layout.operator(VOLSKIN_OT_bake.bl_idname)
        if settings.last_report:
            box = layout.box()
            for line in settings.last_report.split("\n"):
                box.label(text=line, icon="ERROR" if line.startswith("warning:") else "NONE")


class VolskinPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    module_path: bpy.props.StringProperty(name="volskin Python module folder (build/python)", subtype="DIR_PATH")

    def draw(self, context):
        self.layout.prop(self, "module_path")


classes = (VolskinSettings, VOLSKIN_OT_bake, VOLSKIN_PT_panel, VolskinPreferences)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Scene.volskin = bpy.props.PointerProperty(type=VolskinSettings)
    bpy.app.handlers.frame_change_pre.append(_frame_change)


def unregister():
    if _frame_change in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(_frame_change)
    del bpy.types.Scene.volskin
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
