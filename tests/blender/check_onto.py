"""Imports glTF files into Blender and reports what it built, for tests/export_onto.rs
(export onto B's own file: the character must come back whole).

    python check_onto.py SPEC.json

SPEC is a JSON list of file paths. Each is imported into a fresh factory scene with
Blender's glTF importer (default options) and one line `ONTO {json}` is printed per file:
the armatures, meshes (with their vertex counts, UV layers and material names),
materials (with the images their node trees use), images (with their pixel sizes) and
actions by name.
"""

import json
import sys

import bpy


def describe(path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.import_scene.gltf(filepath=path)
    if result != {"FINISHED"}:
        raise RuntimeError(f"importing {path}: {result}")
    meshes = []
    for obj in bpy.context.scene.objects:
        if obj.type != "MESH":
            continue
        meshes.append(
            {
                "name": obj.name,
                "vertices": len(obj.data.vertices),
                "uv_layers": len(obj.data.uv_layers),
                "materials": [m.name for m in obj.data.materials if m is not None],
                "skinned": any(m.type == "ARMATURE" for m in obj.modifiers),
            }
        )
    materials = {}
    for mat in bpy.data.materials:
        images = []
        if mat.node_tree is not None:
            images = [
                n.image.name
                for n in mat.node_tree.nodes
                if n.type == "TEX_IMAGE" and n.image is not None
            ]
        materials[mat.name] = images
    return {
        "path": path,
        "armatures": [o.name for o in bpy.context.scene.objects if o.type == "ARMATURE"],
        "meshes": meshes,
        "materials": materials,
        "images": {i.name: list(i.size) for i in bpy.data.images},
        "actions": sorted(a.name for a in bpy.data.actions),
    }


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    for path in spec:
        print("ONTO " + json.dumps(describe(path)), flush=True)


main()
