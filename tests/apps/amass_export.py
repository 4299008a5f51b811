"""Helpers of the motion-export AMASS CTest cases (NumPy only).

  amass_export.py body-model DIR      writes DIR/male/model.npz and DIR/female/model.npz: a
                                      52-joint SMPL-H-like model, Y up like SMPL's rest pose
  amass_export.py check FILE.npz      checks the AMASS (or smpl-params) layout as np.load sees it
  amass_export.py kit-joints OUT.npy  writes random KIT-shaped joints [8, 21, 3]
  amass_export.py compare OURS BACK   bone directions of OURS [T, 22, 3] vs BACK [T, 22+, 3]
"""
import os
import sys

import numpy as np

PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19,
           20, 22, 23, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35,
           21, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50]
# A standing body, metres, Y up, facing +Z, left side at +x (bone vectors, parent -> joint).
LEFT_BODY = {1: (0.06, -0.09, 0.0), 3: (0.0, 0.11, -0.03), 4: (0.04, -0.37, 0.0),
             6: (0.0, 0.13, 0.03), 7: (-0.01, -0.40, -0.04), 9: (0.0, 0.06, 0.0),
             10: (0.02, -0.06, 0.12), 12: (0.0, 0.21, -0.03), 13: (0.07, 0.11, -0.01),
             15: (0.0, 0.09, 0.05), 16: (0.11, 0.05, -0.02), 18: (0.26, -0.01, -0.02),
             20: (0.25, 0.01, 0.0)}
TRIAD_CHILDREN = {1, 2, 3, 12, 13, 14}


def body_model(out):
    bones = np.zeros((52, 3))
    for j, v in LEFT_BODY.items():
        bones[j] = v
        right = {1: 2, 4: 5, 7: 8, 10: 11, 13: 14, 16: 17, 18: 19, 20: 21}.get(j)
        if right:
            bones[right] = (-v[0], v[1], v[2])
    for j in range(22, 52):  # fingers: 3 cm steps out of the wrist
        bones[j] = (0.03 if j < 37 else -0.03, 0.0, 0.01 * ((j - 22) % 15 // 3 - 2))
    joints = np.zeros((52, 3))
    joints[0] = (0.0, -0.35, 0.0)  # SMPL's pelvis sits below the origin
    for j in range(1, 52):
        joints[j] = joints[PARENTS[j]] + bones[j]
    kintree = np.array([[4294967295] + PARENTS[1:], list(range(52))], dtype=np.int64)
    for g in ("male", "female"):
        os.makedirs(os.path.join(out, g), exist_ok=True)
        np.savez(os.path.join(out, g, "model.npz"), J_regressor=np.eye(52), v_template=joints,
                 shapedirs=np.zeros((52, 3, 16)), kintree_table=kintree)


def check(path):
    d = np.load(path)
    if "pose" in d.files:  # --format smpl-params
        assert sorted(d.files) == ["betas", "gender", "mocap_framerate", "pose", "trans"], d.files
        T = d["pose"].shape[0]
        assert d["pose"].shape == (T, 72) and d["trans"].shape == (T, 3), (d["pose"].shape, d["trans"].shape)
        assert d["betas"].shape == (10,) and not np.any(d["pose"][:, 66:])
        print("smpl npz: %d frames, gender %s, betas %s" % (T, str(d["gender"]), d["betas"][:3]))
        return
    assert sorted(d.files) == ["betas", "gender", "mocap_framerate", "poses", "trans"], d.files
    T = d["poses"].shape[0]
    assert d["poses"].shape == (T, 156) and d["poses"].dtype == np.float64, d["poses"].shape
    assert d["trans"].shape == (T, 3), d["trans"].shape
    assert d["betas"].shape == (16,), d["betas"].shape
    assert not np.any(d["poses"][:, 66:]), "hands not at rest"
    print("amass npz: %d frames, gender %s, %g fps, up axis %s" % (
        T, str(d["gender"]), float(d["mocap_framerate"]), "z" if np.ptp(d["trans"][:, 2]) < 0.2 else "?"))


def compare(ours_path, back_path):
    # float64: arccos of float32 cosines near 1 alone is ~0.03 deg off
    ours = np.load(ours_path).astype(np.float64)
    back = np.load(back_path)[:, :22].astype(np.float64)
    assert ours.shape == back.shape, (ours.shape, back.shape)
    worst = {True: 0.0, False: 0.0}
    for j in range(1, 22):
        u = ours[:, j] - ours[:, PARENTS[j]]
        v = back[:, j] - back[:, PARENTS[j]]
        c = np.sum(u * v, -1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
        ang = np.degrees(np.arccos(np.clip(c, -1, 1))).max()
        worst[j in TRIAD_CHILDREN] = max(worst[j in TRIAD_CHILDREN], ang)
    msg = "bone directions: %.2e deg (one-child joints), %.2f deg (pelvis/spine3 children)" % (
        worst[False], worst[True])
    if worst[False] > 1.0:
        sys.exit(msg + ": more than 1 deg")
    print(msg + ": ok")


def kit_joints(out):
    np.save(out, np.random.default_rng(1).normal(size=(8, 21, 3)).astype(np.float32))


if __name__ == "__main__":
    {"body-model": body_model, "check": check, "compare": compare, "kit-joints": kit_joints}[sys.argv[1]](*sys.argv[2:])
