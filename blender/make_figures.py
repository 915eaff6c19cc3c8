"""The Blender pictures of docs/python.md: the Khronos Fox through FBX, baked by the add-on.

  render (headless):   blender -b --factory-startup --python blender/make_figures.py -- render DATA_DIR WORK OUT.png
  panel (needs a display; xvfb-run gives one):
      xvfb-run -s "-screen 0 1500x900x24" blender --factory-startup --enable-event-simulate \
          --python blender/make_figures.py -- panel DATA_DIR WORK OUT.png

Both need the volskin module: VOLSKIN_PYTHON_PATH=build/python. Like blender/tests/test_addon.py
they import Fox.glb, export it to FBX with Blender's exporter, start a new scene and import the FBX.
`render`: a Workbench render of the Run frame where LBS loses the most volume: Armature only
(LBS), the Mesh Cache output and the shape-key output side by side, the corrected ones coloured by
how far volskin moved each vertex (blue 0 → red the frame's largest). `panel`: a screenshot of the 3D
view with the add-on's sidebar panel after a shape-key bake.
"""
import json
import os
import shutil
import sys

import bpy
import numpy as np

if not hasattr(np, "bool") or np.bool is not bool:  # Debian's Blender 3.4 glTF importer needs it
    np.bool = bool

argv = sys.argv[sys.argv.index("--") + 1:]
mode, data, work, out = argv[0], argv[1], argv[2], os.path.abspath(argv[3])
fox = os.path.join(data, "khronos", "Fox.glb")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
work = os.path.abspath(work)


def fox_from_fbx(output):
    """The Fox imported from the FBX Blender exports from the glTF; the add-on registered; the
    deformed mesh selected and active; the add-on set to bake into work/bake with `output`
    (MESH_CACHE or SHAPE_KEYS). Returns the add-on, the mesh, its armature, the scene and the
    add-on's settings."""
    if mode == "render":
        bpy.ops.wm.read_factory_settings(use_empty=True)
    else:  # keep the window's layout: empty the scene only
        for o in list(bpy.data.objects):
            bpy.data.objects.remove(o)
    bpy.ops.import_scene.gltf(filepath=fox)
    fbx = os.path.join(work, "fox.fbx")
    bpy.ops.export_scene.fbx(filepath=fbx, bake_anim=True, bake_anim_use_all_actions=True,
                             bake_anim_use_nla_strips=False, add_leaf_bones=False)
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    for a in list(bpy.data.actions):
        bpy.data.actions.remove(a)
    bpy.ops.import_scene.fbx(filepath=fbx)
    import volskin_addon
    if not hasattr(bpy.types.Scene, "volskin"):
        volskin_addon.register()
    obj = next(o for o in bpy.context.scene.objects if o.type == "MESH" and volskin_addon.armature_of(o))
    for o in bpy.context.scene.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    settings = scene.volskin
    settings.directory = os.path.join(work, "bake")
    settings.output = output
    return volskin_addon, obj, volskin_addon.armature_of(obj).object, scene, settings


def actions_of():
    return [a for a in bpy.data.actions if any(fc.data_path.startswith("pose.bones") for fc in a.fcurves)]


def worst_run_frame(directory):
    with open(os.path.join(directory, "volskin_report.json")) as f:
        actions = json.load(f)["actions"]
    run = next(name for name in actions if "Run" in name)
    worst = min(actions[run]["curve"], key=lambda c: c["lbs"] / c["rest"])
    return run, worst["frame"], worst["lbs"] / worst["rest"] - 1


def render():
    addon, obj, armature, scene, settings = fox_from_fbx("MESH_CACHE")
    assert bpy.ops.volskin.bake() == {"FINISHED"}
    run, frame, loss = worst_run_frame(settings.directory)
    armature.animation_data.action = bpy.data.actions[run]
    scene.frame_set(frame)
    cache = obj.modifiers[addon.MODIFIER]

    def evaluated():
        return addon.evaluated_positions(obj, bpy.context.evaluated_depsgraph_get())[0]

    cache.show_viewport = False
    lbs = evaluated()
    cache.show_viewport = True
    corrected = evaluated()
    # Colour: how far volskin moved each vertex at this frame (a point colour attribute, which the
    # Armature modifier, the Mesh Cache and the shape keys carry through).
    shift = np.linalg.norm(corrected - lbs, axis=1)
    t = shift / max(float(shift.max()), 1e-12)
    colours = np.column_stack([0.15 + 0.8 * t, 0.25 + 0.5 * (1 - np.abs(2 * t - 1)), 0.95 - 0.8 * t, np.ones_like(t)])
    attribute = obj.data.color_attributes.new("volskin_shift", "FLOAT_COLOR", "POINT")
    attribute.data.foreach_set("color", colours.astype(np.float32).reshape(-1))
    grey = obj.data.color_attributes.new("grey", "FLOAT_COLOR", "POINT")
    grey.data.foreach_set("color", np.tile(np.float32([0.6, 0.6, 0.6, 1]), len(t)))

    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.show_cavity = False
    scene.render.resolution_x, scene.render.resolution_y = 560, 460
    scene.render.film_transparent = False
    world = bpy.data.worlds.new("world")
    world.color = (0.9, 0.9, 0.9)
    scene.world = world
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    lo, hi = corrected.min(axis=0), corrected.max(axis=0)
    centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    from mathutils import Vector
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = size * 0.85
    cam.data.shift_y = -0.07  # the model a little above the middle, the caption below it
    cam.location = Vector(centre) + Vector((size * 0.9, -size * 1.2, size * 0.35))
    cam.rotation_euler = (Vector(centre) - cam.location).to_track_quat("-Z", "Y").to_euler()
    label = bpy.data.objects.new("label", bpy.data.curves.new("label", "FONT"))
    scene.collection.objects.link(label)
    label.parent = cam
    label.location = (-size * 0.4, -size * 0.27, -size)  # bottom left of the view, in camera space
    label.data.size = size * 0.03
    label.color = (0.05, 0.05, 0.05, 1)

    panels = []
    welded = addon.rest_arrays(obj, armature)

    def volume_change(points):
        rest, triangles, _, _ = welded
        _, weld = np.unique(rest, axis=0, return_inverse=True)
        weld = weld.reshape(-1)

        def volume(p):
            w = np.zeros((weld.max() + 1, 3))
            w[weld] = p
            w -= w.mean(axis=0)
            a, b, c = (w[weld[triangles[:, k]]] for k in range(3))
            return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c)))) / 6.0
        return volume(points) / volume(rest) - 1

    def shoot(name, colour_by_shift, text):
        scene.display.shading.color_type = "VERTEX"
        obj.data.color_attributes.active_color = attribute if colour_by_shift else grey
        label.data.body = text
        path = os.path.join(work, name + ".png")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(path)
        panels.append(np.array(img.pixels[:]).reshape(img.size[1], img.size[0], 4))

    cache.show_render = False
    shoot("lbs", False, f"Armature only (LBS): volume {100 * loss:+.2f} %\n{run.split('|')[-1]} frame {frame}, the Fox from FBX")
    cache.show_render = True
    shoot("mesh_cache", True, f"volskin Mesh Cache (PC2): volume {100 * volume_change(corrected):+.1e} %\n"
                              f"moved by up to {shift.max():.2f} ({100 * shift.max() / size:.1f} % of the size, red)")
    settings.output = "SHAPE_KEYS"
    assert bpy.ops.volskin.bake() == {"FINISHED"}
    armature.animation_data.action = bpy.data.actions[run]
    scene.frame_set(frame)
    keys = sum(1 for k in obj.data.shape_keys.key_blocks if k.name.startswith(addon.KEY_PREFIX))
    shaped = evaluated()
    shoot("shape_keys", True, f"volskin shape keys ({keys} keys): volume {100 * volume_change(shaped):+.1e} %\n"
                                     f"{np.linalg.norm(shaped - corrected, axis=1).max() / size:.1e} of the size from the Mesh Cache")
    both = np.concatenate(panels, axis=1)
    image = bpy.data.images.new("figure", both.shape[1], both.shape[0], alpha=True)
    image.pixels = both.reshape(-1)
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.compression = 100
    image.save_render(out, scene=scene)
    print("make_figures: wrote", out, f"({run} frame {frame}, LBS {100 * loss:+.2f} %, largest shift {shift.max():.3f})")


def panel():
    addon, obj, armature, scene, settings = fox_from_fbx("SHAPE_KEYS")
    window = bpy.context.window_manager.windows[0]
    area = max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width * a.height)
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, area=area, region=region, active_object=obj, object=obj):
        assert bpy.ops.volskin.bake() == {"FINISHED"}
    run, frame, _ = worst_run_frame(settings.directory)
    armature.animation_data.action = bpy.data.actions[run]
    scene.frame_set(frame)
    space = area.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    space.overlay.show_overlays = True
    sidebar = next(r for r in area.regions if r.type == "UI")

    def frame_it():
        from mathutils import Euler
        view = space.region_3d
        view.view_perspective = "PERSP"
        view.view_rotation = Euler((1.25, 0.0, 0.75)).to_quaternion()  # three-quarter, from the fox's left
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.view3d.view_selected()
        # The sidebar's volskin tab: Blender 3.4 has no API to select one; a click on it (the fourth
        # tab: Item, Tool, View, volskin; about 45 pixels each from the top at UI scale 1) does it
        # (this needs --enable-event-simulate).
        x, y = sidebar.x + sidebar.width - 10, sidebar.y + sidebar.height - 160
        window.event_simulate("MOUSEMOVE", "NOTHING", x=x, y=y)
        window.event_simulate("LEFTMOUSE", "PRESS", x=x, y=y)
        window.event_simulate("LEFTMOUSE", "RELEASE", x=x, y=y)
        window.event_simulate("MOUSEMOVE", "NOTHING", x=region.x + 10, y=region.y + 10)

    def shoot():
        with bpy.context.temp_override(window=window, area=area):
            bpy.ops.screen.screenshot_area(filepath=out)
        print("make_figures: wrote", out)
        bpy.ops.wm.quit_blender()
    bpy.app.timers.register(frame_it, first_interval=0.5)
    bpy.app.timers.register(shoot, first_interval=2.0)


if mode == "render":
    render()
elif mode == "panel":
    bpy.context.preferences.view.show_splash = False
    bpy.app.timers.register(lambda: panel() and None, first_interval=1.0)
else:
    raise SystemExit(f"make_figures: unknown mode {mode!r} (render, panel)")
