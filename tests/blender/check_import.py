"""Imports our exports into Blender and reports what it built, for tests/blender.rs.

    python check_import.py SPEC.json

SPEC is a JSON list of {"path", "format": "glb"|"bvh", "fps", "frames": [clip frames]}.
Each file is imported into a fresh factory scene at the clip's fps, and one JSON line
is printed per file: the armature's bone names and each one's parent, the action's frame range and the number
of keyframes on each of its F-curves (min, max, and the distinct keyed frames over all
of them), and at each requested frame the world positions of every pose bone's head
and tail (a BVH End Site is no bone, but its parent's tail), in our Y-up axes ((x, y, z) = Blender's (x, z, -y)) and Blender units (metres for glTF,
the file's units for BVH).
"""

import json
import sys

import bpy
from bpy_extras import anim_utils

from common import blender_frame, import_file, reset_scene


def fcurves(obj):
    anim = obj.animation_data
    if anim is None or anim.action is None:
        return None, []
    bag = anim_utils.action_get_channelbag_for_slot(anim.action, anim.action_slot)
    return anim.action, list(bag.fcurves) if bag is not None else []


def y_up(p):
    """Blender's Z-up world to our Y-up one (the importers' -Z forward, Y up)."""
    return [p.x, p.z, -p.y]


def check(item):
    scene = reset_scene(item["fps"])
    arm = import_file(item["path"], item["format"])
    action, curves = fcurves(arm)
    counts = [len(c.keyframe_points) for c in curves]
    keyed = {round(k.co[0], 3) for c in curves for k in c.keyframe_points}
    positions = {}
    for f in item["frames"]:
        frame = blender_frame(item["format"], f)
        scene.frame_set(frame)
        evaluated = arm.evaluated_get(bpy.context.evaluated_depsgraph_get())
        world = evaluated.matrix_world
        heads, tails = {}, {}
        for pb in evaluated.pose.bones:
            heads[pb.name] = y_up(world @ pb.head)
            tails[pb.name] = y_up(world @ pb.tail)
        positions[str(f)] = {"heads": heads, "tails": tails}
    return {
        "path": item["path"],
        "armature": arm.name,
        "bones": [b.name for b in arm.data.bones],
        "parents": {b.name: b.parent.name if b.parent else None for b in arm.data.bones},
        "action": action.name if action else None,
        "frame_range": list(action.frame_range) if action else None,
        "fcurves": len(curves),
        "keys_min": min(counts, default=0),
        "keys_max": max(counts, default=0),
        "keyed_frames": len(keyed),
        "first_keyed_frame": min(keyed, default=None),
        "last_keyed_frame": max(keyed, default=None),
        "scene_fps": scene.render.fps / scene.render.fps_base,
        "positions": positions,
    }


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    for item in spec:
        print("REPORT " + json.dumps(check(item)), flush=True)


if __name__ == "__main__":
    main()
