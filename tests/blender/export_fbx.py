"""Imports files into Blender and writes each scene as FBX and as GLB, for
tests/fbx_import.rs (the FBX and the glTF of the same character must import to the same
joints).

    python export_fbx.py SPEC.json

SPEC is a JSON list of {"path", "format": "glb"|"bvh", "fps", "bvh_scale", "fbx",
"glb", "axis_up": "Y"|"Z", "prefix"}. Each file is imported into a fresh factory scene
at its fps (as export_gltf.py does); with a `prefix` (Mixamo's "mixamorig:") every bone
is renamed PREFIX + name; the scene is then written to `fbx` with Blender's FBX exporter
(binary FBX 7.4, the scene range set to the active action's, the active action baked at every frame without simplification, no
leaf bones, `axis_up` up, centimetre unit scale) and to `glb` with its glTF exporter (as
export_gltf.py). One line `EXPORTED {json}` per file.
"""

import json
import sys

import bpy

from common import import_file, reset_scene


def export(item):
    reset_scene(item["fps"])
    arm = import_file(item["path"], item["format"], item.get("bvh_scale", 1.0))
    # Both exporters over the action's frames (the FBX exporter bakes the scene range).
    action = arm.animation_data.action if arm.animation_data else None
    if action is not None:
        start, end = action.frame_range
        bpy.context.scene.frame_start = int(round(start))
        bpy.context.scene.frame_end = int(round(end))
    prefix = item.get("prefix") or ""
    if prefix:
        for bone in arm.data.bones:
            bone.name = prefix + bone.name
    up = item.get("axis_up", "Y")
    result = bpy.ops.export_scene.fbx(
        filepath=item["fbx"],
        axis_up=up,
        axis_forward="-Z" if up == "Y" else "Y",
        apply_unit_scale=True,
        apply_scale_options="FBX_SCALE_UNITS",
        add_leaf_bones=False,
        bake_anim=True,
        bake_anim_use_all_bones=True,
        bake_anim_use_nla_strips=False,
        bake_anim_use_all_actions=False,
        bake_anim_force_startend_keying=True,
        bake_anim_step=1.0,
        bake_anim_simplify_factor=0.0,
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"exporting {item['fbx']}: {result}")
    result = bpy.ops.export_scene.gltf(
        filepath=item["glb"],
        export_format="GLB",
        export_yup=True,
        export_animations=True,
        export_animation_mode="ACTIVE_ACTIONS",
        export_force_sampling=True,
        export_frame_step=1,
        export_optimize_animation_size=False,
        export_optimize_animation_keep_anim_armature=True,
    )
    if result != {"FINISHED"}:
        raise RuntimeError(f"exporting {item['glb']}: {result}")
    return {"path": item["path"], "fbx": item["fbx"], "glb": item["glb"], "bones": len(arm.data.bones)}


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    for item in spec:
        print("EXPORTED " + json.dumps(export(item)), flush=True)


main()
