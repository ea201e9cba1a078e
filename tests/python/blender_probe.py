"""Run inside Blender (blender -b --python blender_probe.py -- FORMAT FILE FPS OUT.json FRAME...):
import a GLB or BVH with Blender's own importers, then write the armature's bone names, the
action's frame range and every bone head's world position at the given scene frames."""
import json
import sys

import bpy

fmt, path, fps, out = sys.argv[sys.argv.index("--") + 1:][:4]
frames = [int(f) for f in sys.argv[sys.argv.index("--") + 5:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = round(float(fps)), round(float(fps)) / float(fps)
if fmt == "glb":
    # SMOOTH: Blender 3.4's default shading guess ("NORMALS") uses np.bool, which numpy 1.24 (Debian 12's) removed.
    bpy.ops.import_scene.gltf(filepath=path, import_shading="SMOOTH")
else:
    # Blender 3.4's BVH importer opens the file with mode "rU", which Python 3.11 (Debian 12's) refuses:
    # give that module an open() that drops the "U" (the importer itself is untouched).
    import builtins
    import io_anim_bvh.import_bvh as import_bvh
    import_bvh.open = lambda file, mode="r", *a, **k: builtins.open(file, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(filepath=path, axis_forward="-Z", axis_up="Y", global_scale=1.0, frame_start=1,
                            use_fps_scale=False, update_scene_fps=False, update_scene_duration=True)
arm = next(o for o in scene.objects if o.type == "ARMATURE")
action = arm.animation_data.action
result = {"bones": [b.name for b in arm.data.bones], "frame_range": list(action.frame_range),
          "positions": {}}
for f in frames:
    scene.frame_set(f)
    result["positions"][str(f)] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
with open(out, "w") as fh:
    json.dump(result, fh)
