"""BVH / GLB / foot cleanup / rendering through bipo_motion against the motion-* tools."""
import os
import unittest

import numpy as np

import bipo_test_util as u

u.require_data("humanml3d-samples")
import bipo_motion as bm  # noqa: E402

S = u.samples_dir()
FEATS = os.path.join(S, "new_joint_vecs", "012314.npy")
JOINTS = os.path.join(S, "new_joints", "012314.npy")


def read(path):
    with open(path, "rb") as f:
        return f.read()


class Interchange(u.TempDirCase):
    def test_import_bvh_equals_motion_import(self):
        bvh = os.path.join(u.data_dir(), "bvh", "cmu_01_01_cgspeed.bvh")
        if not os.path.exists(bvh):
            self.skipTest("no bvh fixtures")
        u.tool("motion-import", bvh, "--units", "in", "-o", self.path("j.npy"))
        j = bm.import_bvh(bvh, units="in")
        self.assertEqual(j.shape[1:], (22, 3))
        self.assertBytesEqual(j, np.load(self.path("j.npy")))
        u.tool("motion-import", bvh, "--fps", "30", "--units", "cm", "-o", self.path("j30.npy"))
        self.assertBytesEqual(bm.import_bvh(bvh, fps=30, units="cm"), np.load(self.path("j30.npy")))

    def test_export_bvh_equals_motion_export(self):
        for src in (FEATS, JOINTS):
            for bones in ("clip", "skeleton", "off"):
                u.tool("motion-export", src, "-o", self.path("cli.bvh"), "--units", "cm", "--fix-feet", "--bone-lengths", bones)
                bm.export_bvh(np.load(src), self.path("py.bvh"), units="cm", fix_feet=True, bone_lengths=bones)
                self.assertEqual(read(self.path("py.bvh")), read(self.path("cli.bvh")))
            # the default projects, as motion-export's does
            bm.export_bvh(np.load(src), self.path("py_default.bvh"), units="cm", fix_feet=True)
            u.tool("motion-export", src, "-o", self.path("cli_default.bvh"), "--units", "cm", "--fix-feet")
            self.assertEqual(read(self.path("py_default.bvh")), read(self.path("cli_default.bvh")))
            self.assertNotEqual(read(self.path("py_default.bvh")), read(self.path("py.bvh")))
        # BVH -> our joints -> BVH: the exported file imports back to the same joints.
        j = np.load(JOINTS)
        bm.export_bvh(j, self.path("ours.bvh"))
        back = bm.import_bvh(self.path("ours.bvh"), preset="ours")
        self.assertLess(np.abs(back - j).max(), 1e-3)

    def test_export_glb_equals_motion_export(self):
        u.tool("motion-export", FEATS, "-o", self.path("cli.glb"))
        bm.export_glb(np.load(FEATS), self.path("py.glb"), name="012314")
        self.assertEqual(read(self.path("py.glb")), read(self.path("cli.glb")))
        u.tool("motion-export", FEATS, "-o", self.path("cli_off.glb"), "--bone-lengths", "off")
        bm.export_glb(np.load(FEATS), self.path("py_off.glb"), name="012314", bone_lengths="off")
        self.assertEqual(read(self.path("py_off.glb")), read(self.path("cli_off.glb")))
        with self.assertRaisesRegex(ValueError, "bone lengths: unknown mode 'x'"):
            bm.export_glb(np.load(FEATS), self.path("x.glb"), bone_lengths="x")

    def test_fix_feet_equals_motion_fix_feet(self):
        for src in (FEATS, JOINTS):
            u.tool("motion-fix-feet", src, "-o", self.path("f.npy"))
            self.assertBytesEqual(bm.fix_feet(np.load(src)), np.load(self.path("f.npy")))

    def test_render_png_equals_motion_render(self):
        u.tool("motion-render", FEATS, "-o", self.path("cli.png"), "--size", "96x96", "--frames", "3")
        n = bm.render(bm.read_records(FEATS), self.path("py.png"), width=96, height=96, filmstrip_frames=3)
        self.assertGreater(n, 0)
        self.assertEqual(read(self.path("py.png")), read(self.path("cli.png")))

    def test_render_mp4_of_records(self):
        recs = bm.read_records(S)[:2]
        n = bm.render(recs, self.path("v.mp4"), width=96, height=96, title="two clips")
        self.assertEqual(n, 199 if recs[1].name == "011673" else max(r.data.shape[0] for r in recs))
        self.assertGreater(os.path.getsize(self.path("v.mp4")), 1000)

    def test_errors(self):
        with self.assertRaisesRegex(ValueError, "rest"):
            bm.export_bvh(np.load(JOINTS), self.path("x.bvh"), rest="a-pose")
        with self.assertRaisesRegex(ValueError, r"\.gif|expected"):
            bm.render(np.load(FEATS), self.path("x.gif"))
        with self.assertRaisesRegex(ValueError, "expected joints"):
            bm.fix_feet(np.zeros((4,), np.float32))


if __name__ == "__main__":
    u.main()
