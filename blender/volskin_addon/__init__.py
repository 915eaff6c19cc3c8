"""volskin for Blender: bakes the volume correction of an armature-deformed mesh, per action.

Blender's own deformation (the evaluated mesh, whatever the rig was imported from) is read back
frame by frame, corrected by the volskin Python module (its posed positions in, corrected positions
out) and written as PC2 point caches replayed by a Mesh Cache modifier (exact, float32).
See docs/python.md in the volskin sources.
"""
bl_info = {
    "name": "volskin",
    "author": "volskin",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > volskin",
    "description": "Restore the volume that linear blend skinning loses: bake a volume-corrected Mesh Cache per action",
    "category": "Animation",
}

import json
import os
import struct
import sys

import bpy
from bpy.app.handlers import persistent

MODIFIER = "volskin"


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
    """World-space rest positions, triangles and the 4 largest bone weights of every vertex."""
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
    bones = {b.name: i for i, b in enumerate(armature.data.bones)}
    group_bone = {g.index: bones.get(g.name, -1) for g in obj.vertex_groups}
    width = 4
    joints = np.zeros((n, width), dtype=np.int64)
    weights = np.zeros((n, width))
    for v in mesh.vertices:
        pairs = sorted(((g.weight, group_bone.get(g.group, -1)) for g in v.groups
                        if group_bone.get(g.group, -1) >= 0 and g.weight > 0), reverse=True)[:width]
        if not pairs:
            pairs = [(1.0, 0)]
        for k, (w, b) in enumerate(pairs):
            joints[v.index, k], weights[v.index, k] = b, w
    return rest, tris.reshape(-1, 3), joints, weights


def skin_matrices(obj, armature):
    """Per bone, the world-space map from the rest shape to the current pose (k, 4, 4)."""
    import numpy as np
    aw = armature.matrix_world
    inv = aw.inverted()
    return np.array([np.array(aw @ pb.matrix @ pb.bone.matrix_local.inverted() @ inv) for pb in
                     (armature.pose.bones[b.name] for b in armature.data.bones)])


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


def write_pc2(path, frames, start):
    import numpy as np
    data = np.ascontiguousarray(frames, dtype="<f4")
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<12siiffi", b"POINTCACHE2\0", 1, data.shape[1], float(start), 1.0, data.shape[0]))
        f.write(data.tobytes())
    os.replace(tmp, path)


def volskin_options(settings):
    options = {"method": settings.method, "strength": settings.strength, "contact": settings.contact,
               "contact_scope": "frame", "gamma_smooth": settings.gamma_smooth}
    if settings.segment != "none":
        options["segment"] = settings.segment
    return options


def bake(context, obj, actions, directory, settings, report=print, frame_step=1):
    """Bakes `actions` of obj's armature into PC2 files in `directory` and sets up the Mesh Cache.
    Returns the report dict (also written as volskin_report.json)."""
    import numpy as np
    volskin = _import_volskin()
    modifier = armature_of(obj)
    if modifier is None:
        raise RuntimeError(f"{obj.name}: no Armature modifier with an armature object")
    armature = modifier.object
    cache = obj.modifiers.get(MODIFIER)
    if cache is not None:
        cache.show_viewport = cache.show_render = False
    rest, tris, joints, weights = rest_arrays(obj, armature)
    character = volskin.Character.from_arrays(rest, tris, joints, weights, name=obj.name, **volskin_options(settings))
    os.makedirs(directory, exist_ok=True)
    scene = context.scene
    wm = context.window_manager
    saved_action = armature.animation_data.action if armature.animation_data else None
    saved_frame = scene.frame_current
    if armature.animation_data is None:
        armature.animation_data_create()
    spans = [(a, int(a.frame_range[0]), int(a.frame_range[1])) for a in actions]
    total = sum(len(range(s, e + 1, frame_step)) for _, s, e in spans)
    summary = {"object": obj.name, "warnings": list(character.warnings), "actions": {}}
    caches = {}
    done = 0
    wm.progress_begin(0, max(total, 1))
    try:
        for action, start, end in spans:
            armature.animation_data.action = action
            frames, curve = [], []
            inverse = None
            for f in range(start, end + 1, frame_step):
                scene.frame_set(f)
                depsgraph = context.evaluated_depsgraph_get()
                posed, world = evaluated_positions(obj, depsgraph)
                corrected = character.correct_positions(posed, joints=[skin_matrices(obj, armature)])
                volumes = character.volumes()
                curve.append({"frame": f, "rest": sum(volumes["rest"]), "lbs": sum(volumes["before"]),
                              "corrected": sum(volumes["after"])})
                if inverse is None:
                    inverse = np.linalg.inv(world)
                frames.append(corrected @ inverse[:3, :3].T + inverse[:3, 3])
                done += 1
                wm.progress_update(done)
            name = bpy.path.clean_name(action.name)
            path = os.path.join(directory, f"{name}.pc2")
            write_pc2(path, np.array(frames), start)
            caches[action.name] = path
            lbs = [c["lbs"] / c["rest"] - 1 for c in curve]
            err = [abs(c["corrected"] / c["rest"] - 1) for c in curve]
            summary["actions"][action.name] = {"pc2": path, "frames": len(curve), "lbs_volume_min": min(lbs),
                                               "lbs_volume_max": max(lbs), "corrected_error_max": max(err),
                                               "curve": curve}
            report({"INFO"}, f"{action.name}: {len(curve)} frames, LBS volume {100 * min(lbs):+.2f}% … "
                             f"{100 * max(lbs):+.2f}%, corrected error {max(err):.1e}")
    finally:
        wm.progress_end()
        if saved_action is not None:
            armature.animation_data.action = saved_action
        scene.frame_set(saved_frame)
    with open(os.path.join(directory, "volskin_report.json"), "w") as f:
        json.dump(summary, f, indent=1)
    obj["volskin_caches"] = json.dumps(caches)
    if cache is None:
        cache = obj.modifiers.new(MODIFIER, "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.deform_mode = "OVERWRITE"
    cache.play_mode = "SCENE"
    cache.time_mode = "FRAME"
    cache.frame_start = 0.0
    cache.frame_scale = 1.0
    cache.interpolation = "LINEAR"
    cache.forward_axis, cache.up_axis = "POS_Y", "POS_Z"
    cache.show_viewport = cache.show_render = True
    if obj.modifiers[-1].name != MODIFIER:  # last: it overwrites the armature's result
        with context.temp_override(object=obj):
            bpy.ops.object.modifier_move_to_index(modifier=MODIFIER, index=len(obj.modifiers) - 1)
    sync_cache(obj)
    settings.last_report = "; ".join(f"{a}: error {s['corrected_error_max']:.1e}" for a, s in summary["actions"].items())
    return summary


def sync_cache(obj):
    """Points the Mesh Cache at the PC2 file of the armature's current action."""
    cache = obj.modifiers.get(MODIFIER)
    modifier = armature_of(obj)
    if cache is None or modifier is None or "volskin_caches" not in obj:
        return
    data = modifier.object.animation_data
    path = json.loads(obj["volskin_caches"]).get(data.action.name if data and data.action else "", "")
    if path and cache.filepath != path:
        cache.filepath = path
    cache.show_viewport = cache.show_render = bool(path)


@persistent
def _frame_change(scene, depsgraph=None):
    for obj in scene.objects:
        if obj.type == "MESH" and MODIFIER in obj.modifiers:
            sync_cache(obj)


class VolskinSettings(bpy.types.PropertyGroup):
    directory: bpy.props.StringProperty(name="Output folder", subtype="DIR_PATH", default="//volskin")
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
    last_report: bpy.props.StringProperty(name="Report", default="")


class VOLSKIN_OT_bake(bpy.types.Operator):
    """Bake volume correction: correct every frame of the chosen actions into a Mesh Cache"""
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
        for prop in ("directory", "all_actions", "method", "strength", "contact", "segment", "gamma_smooth"):
            layout.prop(settings, prop)
        layout.operator(VOLSKIN_OT_bake.bl_idname)
        if settings.last_report:
            for line in settings.last_report.split("; "):
                layout.label(text=line)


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
