"""Imports files into Blender and exports each as GLB, for the reverse check of
tests/blender.rs.

    python export_gltf.py SPEC.json

SPEC is a JSON list of {"path", "format": "glb"|"bvh", "fps", "out", "bvh_scale"}. Each
file is imported into a fresh factory scene at its fps (as check_import.py does, but a
BVH scaled by `bvh_scale`, its metres per unit, since Blender's units are metres in glTF)
and the scene
is written to `out` with Blender's glTF exporter: GLB, +Y up, the active action sampled
at every frame, no keyframe optimisation. One line `EXPORTED {json}` per file.
"""

import json
import sys

import bpy

from common import import_file, reset_scene


def export(item):
    scene = reset_scene(item["fps"])
    arm = import_file(item["path"], item["format"], item.get("bvh_scale", 1.0))
    result = bpy.ops.export_scene.gltf(
        filepath=item["out"],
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
        raise RuntimeError(f"exporting {item['out']}: {result}")
    return {
        "path": item["path"],
        "out": item["out"],
        "bones": len(arm.data.bones),
        "frame_start": scene.frame_start,
        "frame_end": scene.frame_end,
    }


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    for item in spec:
        print("EXPORTED " + json.dumps(export(item)), flush=True)


if __name__ == "__main__":
    main()
