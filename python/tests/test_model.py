"""bipo_motion's model (Tokenizer, Model.generate, Model.edit) against motion-tokenize,
motion-detokenize, motion-generate and motion-edit: the same seed gives the same bytes."""
import os
import unittest

import numpy as np

import bipo_test_util as u

u.require_data("humanml3d-samples")
import bipo_motion as bm  # noqa: E402

if not getattr(bm, "with_model", False):
    print("skipped: bipo_motion was built without LibTorch")
    raise SystemExit(u.SKIP)

S = u.samples_dir()
FEATS = os.path.join(S, "new_joint_vecs", "012314.npy")


class Tokenizer(u.TempDirCase):
    def test_encode_decode_equal_the_tools(self):
        tok = bm.Tokenizer()
        u.tool("motion-tokenize", FEATS, "-o", self.path("t.bipo"))
        (rec,) = bm.read_records(self.path("t.bipo"))
        t = tok.encode(np.load(FEATS))
        self.assertEqual(t.shape, (6, 170 // 4))
        self.assertBytesEqual(t, rec.data)
        self.assertEqual(rec.meta["tokenizer"], tok.hash)
        u.tool("motion-detokenize", self.path("t.bipo"), "-o", self.path("f.npy"))
        f = tok.decode(t)
        self.assertEqual(f.shape, (4 * t.shape[1], 263))
        self.assertBytesEqual(f, np.load(self.path("f.npy")))

    def test_errors(self):
        with self.assertRaises(FileNotFoundError):
            bm.Tokenizer(self.path("none.tok"))
        tok = bm.Tokenizer()
        with self.assertRaisesRegex(ValueError, "features"):
            tok.encode(np.zeros((8, 100), np.float32))
        with self.assertRaisesRegex(ValueError, "integer"):
            tok.decode(np.zeros((6, 3), np.float32))


class Model(u.TempDirCase):
    @classmethod
    def setUpClass(cls):
        cls.model = bm.Model()

    def test_generate_equals_motion_generate(self):
        u.tool("motion-generate", "--text", "a person walks forward", "--seed", "3", "-o", self.path("x.npy"))
        (f,) = self.model.generate(["a person walks forward"], seed=3)
        self.assertEqual(f.shape[1], 263)
        self.assertBytesEqual(f, np.load(self.path("x.npy")))
        # Two prompts and a forced length: one batch, names gen0000, gen0001.
        u.tool("motion-generate", "--text", "a person jumps", "--text", "a person waves", "--seed", "7",
               "--length", "40", "-o", self.path("two.bipo"))
        cli = bm.read_records(self.path("two.bipo"))
        py = self.model.generate(["a person jumps", "a person waves"], seed=7, length=40, records=True)
        self.assertEqual([r.name for r in py], [r.name for r in cli])
        self.assertEqual([r.name for r in py], ["gen0000", "gen0001"])
        for a, b in zip(py, cli):
            self.assertBytesEqual(a.data, b.data)
            self.assertEqual(a.meta, b.meta)
            self.assertEqual(a.data.shape, (40, 263))

    def test_edit_equals_motion_edit(self):
        u.tool("motion-edit", FEATS, "--inpaint", "--text", "a person kicks", "--seed", "5", "-o", self.path("e.bipo"))
        (cli,) = bm.read_records(self.path("e.bipo"))
        (src,) = bm.read_records(FEATS)
        out = self.model.edit(src, task="inpaint", text="a person kicks", seed=5)
        self.assertIsInstance(out, bm.Record)
        self.assertBytesEqual(out.data, cli.data)
        self.assertEqual(out.meta["edits"], cli.meta["edits"])
        arr = self.model.edit(np.load(FEATS), task="inpaint", text="a person kicks", seed=5)
        self.assertBytesEqual(arr, cli.data)
        u.tool("motion-edit", FEATS, "--frames", "40:80", "--parts", "L_Arm,R_Arm", "--text", "a person claps",
               "--seed", "2", "-o", self.path("p.npy"))
        arms = self.model.edit(np.load(FEATS), frames=[(40, 80)], parts=["L_Arm", "R_Arm"], text="a person claps",
                               seed=2)
        self.assertBytesEqual(arms, np.load(self.path("p.npy")))

    def test_errors(self):
        with self.assertRaisesRegex(ValueError, "length"):
            self.model.generate("a person walks", length=500)
        with self.assertRaises(ValueError):
            self.model.edit(np.load(FEATS), text="x")  # no task, no frames
        with self.assertRaisesRegex(ValueError, "(?i)part"):
            self.model.edit(np.load(FEATS), task="inpaint", parts=["Tail"], text="x")
        with self.assertRaises(FileNotFoundError):
            bm.Model(self.path("none.safetensors"))


if __name__ == "__main__":
    u.main()
