"""Imports a glTF into Blender (headless) and prints what arrived as one JSON line after "REPORT ":
the shape keys and their animation curves, every object's transform curves, and the scene fps.

    blender -b --python tests/helpers/blender_gltf_report.py -- file.glb
"""
import json
import sys

import numpy

numpy.bool = bool  # Debian's Blender 3.4 glTF add-on still uses numpy.bool (removed in numpy 1.24)
import bpy  # noqa: E402


def curves(anim):
    action = anim.action if anim else None
    out = {}
    for fc in action.fcurves if action else []:
        keys = [tuple(k.co) for k in fc.keyframe_points]
        values = [v for _, v in keys]
        out[f"{fc.data_path}[{fc.array_index}]"] = {
            "keys": len(keys), "first": keys[0][0] if keys else None, "last": keys[-1][0] if keys else None,
            "min": min(values) if values else None, "max": max(values) if values else None}
    return out


def main():
    path = sys.argv[sys.argv.index("--") + 1]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    objects = {}
    for o in bpy.data.objects:
        entry = {"type": o.type, "curves": curves(o.animation_data)}
        keys = getattr(getattr(o, "data", None), "shape_keys", None)
        if keys:
            entry["shape_keys"] = [k.name for k in keys.key_blocks]
            entry["shape_key_curves"] = curves(keys.animation_data)
        objects[o.name] = entry
    print("REPORT " + json.dumps({"fps": bpy.context.scene.render.fps / bpy.context.scene.render.fps_base,
                                  "objects": objects, "version": bpy.app.version_string}))


main()
