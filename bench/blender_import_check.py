import bpy, sys, math
import numpy
numpy.bool = bool  # Blender 3.4 glTF importer uses np.bool (removed in numpy 1.24)
argv = sys.argv[sys.argv.index("--") + 1:]
kind, path = argv[0], argv[1]
gt = {}
for tok in argv[2:]:
    j, x, y, z = tok.split(",")
    gt[j] = (float(x), -float(z), float(y))  # our Y-up -> Blender Z-up
bpy.ops.wm.read_factory_settings(use_empty=True)
import builtins
_open = builtins.open
def _open_compat(f, mode="r", *a, **k):  # Blender 3.4's BVH importer opens with 'rU' (gone in Python 3.11)
    return _open(f, mode.replace("U", ""), *a, **k)
builtins.open = _open_compat
bpy.context.scene.render.fps = 20
if kind == "bvh":
    bpy.ops.import_anim.bvh(filepath=path, axis_forward="Y", axis_up="Z", global_scale=1.0, rotate_mode="NATIVE", update_scene_fps=True)
else:
    bpy.ops.import_scene.gltf(filepath=path)
arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
print("armature", arm.name, "bones", len(arm.data.bones), "frame range", bpy.context.scene.frame_start, bpy.context.scene.frame_end)
act = arm.animation_data.action if arm.animation_data else None
print("action", act.name if act else None, "fcurves", len(act.fcurves) if act else 0, "range", tuple(act.frame_range) if act else None)
best = None
for f in range(0, 80):
    bpy.context.scene.frame_set(f)
    err = 0.0
    for name, p in gt.items():
        pb = arm.pose.bones[name]
        w = arm.matrix_world @ pb.head
        err = max(err, max(abs(w[k] - p[k]) for k in range(3)))
    if best is None or err < best[0]:
        best = (err, f)
print("RESULT %s max_abs_err %.6f m at blender frame %d" % (kind, best[0], best[1]))
