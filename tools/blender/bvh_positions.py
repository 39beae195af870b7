# World positions of every joint at every frame of a BVH file, as Blender's BVH importer reads
# it: an independent reader for the tests (`cli/tests/blender.rs`). CSV on stdout between the
# lines BEGIN-CSV and END-CSV (Blender prints its own messages around them), header
# `frame,joint,x,y,z`, in the file's own axes (Y up) and units.
#
# Usage: blender -b --factory-startup --python tools/blender/bvh_positions.py -- clip.bvh
# (Debian's `blender` package; `.ci/run` installs it)

import builtins
import sys

import bpy

# Debian's Blender 3.4.1 runs on Python 3.11, which no longer knows the 'rU' mode its BVH
# importer opens files with; read it as plain 'r' (universal newlines are the default).
_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
# Keep the file's scale and frame numbering; Blender turns Y-up into its Z-up world.
bpy.ops.import_anim.bvh(
    filepath=path,
    global_scale=1.0,
    frame_start=1,
    use_fps_scale=False,
    update_scene_fps=False,
    update_scene_duration=True,
    rotate_mode="NATIVE",
    axis_forward="-Z",
    axis_up="Y",
)
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
frames = 0
with open(path) as text:
    for line in text:
        if line.strip().lower().startswith("frames:"):
            frames = int(line.split(":")[1])
            break
print("BEGIN-CSV")
print("frame,joint,x,y,z")
for frame in range(frames):
    bpy.context.scene.frame_set(frame + 1)
    for bone in armature.pose.bones:
        head = armature.matrix_world @ bone.head
        # Blender (x, y, z) with Z up is the file's (x, z, -y) with Y up.
        print(f"{frame},{bone.name},{head.x!r},{head.z!r},{-head.y!r}")
print("END-CSV")
