"""Shared by the Blender check scripts (run with the bpy 5.0.1 venv's python)."""

import bpy


def reset_scene(fps):
    """An empty factory scene at `fps` frames per second, a whole number: the glTF
    importer places a key at frame time * fps * fps_base, so a rate through fps_base would
    put the keys off the frames."""
    if fps < 1 or abs(fps - round(fps)) > 1e-9:
        raise ValueError(f"{fps} fps: only whole frame rates are supported")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = round(fps)
    scene.render.fps_base = 1.0
    return scene


def import_file(path, fmt, bvh_scale=1.0):
    """Imports a .glb (glTF importer, default options) or a .bvh (BVH importer: our
    Y-up, Blender units of `bvh_scale` file units, clip frame k at scene frame 1 + k, no
    fps scaling)."""
    if fmt == "glb":
        result = bpy.ops.import_scene.gltf(filepath=path)
    elif fmt == "bvh":
        result = bpy.ops.import_anim.bvh(
            filepath=path,
            axis_forward="-Z",
            axis_up="Y",
            global_scale=bvh_scale,
            rotate_mode="NATIVE",
            frame_start=1,
            use_fps_scale=False,
            update_scene_fps=False,
            update_scene_duration=True,
        )
    else:
        raise ValueError(f"unknown format {fmt}")
    if result != {"FINISHED"}:
        raise RuntimeError(f"importing {path}: {result}")
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise RuntimeError(f"{path}: {len(armatures)} armatures")
    return armatures[0]


def blender_frame(fmt, clip_frame):
    """The scene frame showing a clip frame: glTF keys at time t land on frame t * fps
    (scene fps = clip fps), BVH frames start at `frame_start` = 1."""
    return clip_frame if fmt == "glb" else clip_frame + 1
