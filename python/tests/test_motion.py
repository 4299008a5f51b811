"""bipo_motion's motion-data functions against the golden HumanML3D files and the motion-* tools."""
import os
import threading
import time
import unittest

import numpy as np

import bipo_test_util as u

u.require_data("humanml3d-samples")
import bipo_motion as bm  # noqa: E402

S = u.samples_dir()


def load(kind, clip):
    return np.load(os.path.join(S, kind, clip + ".npy"))


def read(path):
    with open(path, "rb") as f:
        return f.read()


def qrot(q, v):
    uv = np.cross(q[1:], v)
    return v + 2 * (q[0] * uv + np.cross(q[1:], uv))


def with_rebuilt_last_frame(F, J):
    """Spec 12.3: new_joints plus the dropped last raw frame, rebuilt from the last row."""
    rot, _ = bm.recover_root(F)
    q = rot[-1] * np.array([1, -1, -1, -1])
    lvel = F[-1, 4 + 9 * 21:4 + 9 * 21 + 66].astype(np.float64).reshape(22, 3)
    last = J[-1].astype(np.float64) + np.stack([qrot(q, v) for v in lvel])
    return np.concatenate([J.astype(np.float64), last[None]], axis=0)


GROUPS = {"rot_vel": (0, 1), "lin_vel": (1, 3), "root_y": (3, 4), "ric": (4, 67), "rot6d": (67, 193),
          "local_vel": (193, 259), "foot": (259, 263)}


class Golden(unittest.TestCase):
    """The checks of tests/motion/core/features_test.cpp, through Python."""

    def test_recover_joints_matches_new_joints(self):
        for c in u.SAMPLE_IDS:
            F, J = load("new_joint_vecs", c), load("new_joints", c)
            j = bm.recover_joints(F)
            self.assertEqual(j.dtype, np.float32)
            self.assertEqual(j.shape, J.shape)
            self.assertLessEqual(np.abs(j - J).max(), 1e-5, c)
            jd = bm.recover_joints(F.astype(np.float64))
            self.assertEqual(jd.dtype, np.float64)
            self.assertLessEqual(np.abs(jd - J).max(), 1e-5, c)

    def test_extract_features_with_rebuilt_last_frame(self):
        for c in u.SAMPLE_IDS:
            F, J = load("new_joint_vecs", c), load("new_joints", c)
            P = with_rebuilt_last_frame(F, J)
            E = bm.extract_features(P)
            self.assertEqual(E.shape, F.shape)
            self.assertEqual(E.dtype, np.float64)
            for g, (a, b) in GROUPS.items():
                err = np.abs(E[:, a:b] - F[:, a:b]).max()
                if g == "foot":
                    self.assertEqual(err, 0.0, (c, g))
                else:
                    self.assertLessEqual(err, 1e-4, (c, g))
            Ef = bm.extract_features(P.astype(np.float32))
            self.assertEqual(Ef.dtype, np.float32)
            self.assertLessEqual(np.abs(Ef[:, :259] - F[:, :259]).max(), 1e-4)
            self.assertEqual(np.abs(Ef[:, 259:] - F[:, 259:]).max(), 0.0)

    def test_extract_features_from_new_joints_tail_tolerances(self):
        for c in u.SAMPLE_IDS:
            F, J = load("new_joint_vecs", c), load("new_joints", c)
            E = bm.extract_features(J.astype(np.float64))
            N = F.shape[0]
            self.assertEqual(E.shape[0], N - 1)
            h = max(0, N - 81)
            self.assertLessEqual(np.abs(E[:h, :259] - F[:h, :259]).max(initial=0), 1e-4)
            self.assertEqual(np.abs(E[:h, 259:] - F[:h, 259:]).max(initial=0), 0.0)
            self.assertLessEqual(np.abs(E[h:, :259] - F[h:N - 1, :259]).max(), 0.05)
            self.assertEqual(np.abs(E[h:, 259:] - F[h:N - 1, 259:]).max(), 0.0)

    def test_features_invariant_to_yaw_and_translation(self):
        J = load("new_joints", "012314").astype(np.float64)
        a = np.deg2rad(37.0)
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        Q = J @ R.T + np.array([0.3, 0.0, -1.2])
        self.assertLessEqual(np.abs(bm.extract_features(Q) - bm.extract_features(J)).max(), 1e-9)


class AgainstTools(u.TempDirCase):
    """Each function gives the bytes the matching motion-* tool writes."""

    def test_extract_features_equals_motion_features(self):
        for c in u.SAMPLE_IDS:
            src = os.path.join(S, "new_joints", c + ".npy")
            u.tool("motion-features", src, "-o", self.path("f.npy"))
            self.assertBytesEqual(bm.extract_features(np.load(src)), np.load(self.path("f.npy")))

    def test_mirror_equals_motion_mirror(self):
        for kind, fn in (("new_joints", bm.mirror_joints), ("new_joint_vecs", bm.mirror_features)):
            src = os.path.join(S, kind, "012314.npy")
            u.tool("motion-mirror", src, "-o", self.path("m.npy"))
            m = fn(np.load(src))
            self.assertBytesEqual(m, np.load(self.path("m.npy")))
            self.assertBytesEqual(fn(m), np.load(src))  # an involution
        # float64 stays float64
        self.assertEqual(bm.mirror_features(load("new_joint_vecs", "011673").astype(np.float64)).dtype, np.float64)

    def test_mirror_caption(self):
        self.assertEqual(bm.mirror_caption("Turns LEFT, then right."), "Turns RIGHT, then left.")
        self.assertEqual(bm.mirror_caption("a person walks counterclockwise"), "a person walks clockwise")

    def test_split_and_merge_equal_motion_parts(self):
        src = os.path.join(S, "new_joint_vecs", "012314.npy")
        u.tool("motion-parts", "split", src, "-o", self.path("p.bipo"))
        parts = bm.split_parts(np.load(src))
        self.assertEqual([p.shape[1] for p in parts], [7, 50, 50, 60, 60, 60])
        self.assertEqual(bm.part_names(), ["Root", "R_Leg", "L_Leg", "Backbone", "R_Arm", "L_Arm"])
        (p,) = bm.read_records(self.path("p.bipo"))
        self.assertEqual(p.kind, "parts")
        self.assertBytesEqual(np.concatenate(parts, axis=1), p.data)
        u.tool("motion-parts", "merge", self.path("p.bipo"), "-o", self.path("w.npy"))
        self.assertBytesEqual(bm.merge_parts(parts), np.load(self.path("w.npy")))
        # merge(split(x)) == x up to the float32 average of the copies of the shared joint
        np.testing.assert_allclose(bm.merge_parts(parts), np.load(src), rtol=0, atol=1e-6)
        batched = bm.split_parts(np.stack([np.load(src)] * 2))  # leading dims
        self.assertEqual(batched[1].shape, (2, 170, 50))

    def test_stats_equal_motion_stats(self):
        u.tool("motion-stats", S, "--mean", self.path("Mean.npy"), "--std", self.path("Std.npy"))
        s = bm.Stats()
        for r in bm.read_records(S):
            s.add(r.data)
        self.assertEqual(s.n_rows, 170 + 199 + 128)
        mean, std = s.finish()
        self.assertBytesEqual(mean, np.load(self.path("Mean.npy")))
        self.assertBytesEqual(std, np.load(self.path("Std.npy")))
        # Std is constant within each feature group, as HumanML3D's.
        self.assertEqual(len(np.unique(std[193:259])), 1)
        s.save(self.path("M2.npy"), self.path("S2.npy"))
        self.assertEqual(read(self.path("S2.npy")), read(self.path("Std.npy")))
        u.tool("motion-stats", S, "--mean", self.path("Mb.npy"), "--std", self.path("Sb.npy"), "--feat-bias", "5")
        self.assertBytesEqual(s.finish(feat_bias=5)[1], np.load(self.path("Sb.npy")))

    def test_normalize_equals_motion_norm(self):
        src = os.path.join(S, "new_joint_vecs", "011673.npy")
        mp, sp = os.path.join(S, "Mean.npy"), os.path.join(S, "Std.npy")
        mean, std = bm.load_stats(mp, sp)
        u.tool("motion-norm", src, "--mean", mp, "--std", sp, "-o", self.path("n.npy"))
        n = bm.normalize(np.load(src), mean, std)
        self.assertBytesEqual(n, np.load(self.path("n.npy")))
        u.tool("motion-norm", "--denormalize", self.path("n.npy"), "--mean", mp, "--std", sp, "-o", self.path("d.npy"))
        self.assertBytesEqual(bm.denormalize(n, mean, std), np.load(self.path("d.npy")))
        self.assertLessEqual(np.abs(bm.denormalize(n, mean, std) - np.load(src)).max(), 1e-4)

    def test_records_round_trip_the_tools_stream(self):
        u.tool("motion-features", S, "--split", "all", "-o", self.path("s.bipo"))
        recs = bm.read_records(self.path("s.bipo"))
        self.assertEqual([r.name for r in recs], [r.name for r in bm.read_records(S, dataset_kind="joints")])
        self.assertEqual(recs[0].kind, "features")
        for r in recs:
            clip = os.path.join(S, "new_joints", r.name + ".npy")
            self.assertBytesEqual(r.data, bm.extract_features(np.load(clip)))
        bm.write_records(self.path("t.bipo"), recs)
        raw, written = read(self.path("s.bipo")), read(self.path("t.bipo"))
        self.assertEqual(written, raw)
        self.assertEqual(bm.encode_records(recs), raw)
        self.assertEqual([r.name for r in bm.read_records(raw)], [r.name for r in recs])
        # A Record built in Python, with captions and meta, survives the stream and the tools.
        f = np.load(os.path.join(S, "new_joint_vecs", "012314.npy"))
        r = bm.Record(f, name="x", captions=["a person serves"], meta={"seed": 3, "tags": ["a"]})
        self.assertEqual(r.kind, "features")
        bm.write_records(self.path("one.bipo"), r)
        u.tool("motion-mirror", self.path("one.bipo"), "-o", self.path("m.bipo"))
        (m,) = bm.read_records(self.path("m.bipo"))
        self.assertEqual((m.name, m.captions, m.meta["seed"], m.meta["mirrored"]), ("Mx", ["a person serves"], 3, True))
        self.assertBytesEqual(m.data, bm.mirror_features(f))
        bm.write_records(self.path("one.npy"), r)
        self.assertBytesEqual(np.load(self.path("one.npy")), f)
        self.assertEqual(bm.read_records(read(self.path("one.npy")))[0].kind, "features")

    def test_pack_dataset(self):
        bm.pack_dataset(S, self.path("d.h5"))
        u.tool("motion-pack", S, "-o", self.path("cli.h5"))
        a, b = bm.read_pack(self.path("d.h5")), bm.read_pack(self.path("cli.h5"))
        self.assertEqual(a["names"], b["names"])
        self.assertBytesEqual(a["features"], b["features"])
        self.assertBytesEqual(a["offsets"], b["offsets"])
        i = a["names"].index("012314")
        o = a["offsets"]
        self.assertBytesEqual(a["features"][o[i]:o[i + 1]], load("new_joint_vecs", "012314"))
        self.assertBytesEqual(a["mean"], np.load(os.path.join(S, "Mean.npy")))


class Errors(u.TempDirCase):
    def test_wrong_shape(self):
        with self.assertRaisesRegex(ValueError, r"expected .*\(5, 22, 2\)|\(5, 22, 2\)"):
            bm.extract_features(np.zeros((5, 22, 2), np.float32))
        with self.assertRaisesRegex(ValueError, "no skeleton has 7 joints"):
            bm.extract_features(np.zeros((5, 7, 3), np.float32))
        with self.assertRaisesRegex(ValueError, "feature dim 100"):
            bm.recover_joints(np.zeros((5, 100), np.float32))
        with self.assertRaises(ValueError):
            bm.merge_parts([np.zeros((4, 7), np.float32)])

    def test_wrong_dtype(self):
        with self.assertRaisesRegex(ValueError, "expected a float32 or float64 array, got int64"):
            bm.extract_features(np.zeros((5, 22, 3), np.int64))

    def test_nan(self):
        J = load("new_joints", "012314").copy()
        J[3, 4, 1] = np.nan
        with self.assertRaisesRegex(ValueError, "(?i)nan|finite"):
            bm.extract_features(J)
        F = load("new_joint_vecs", "012314").copy()
        F[2, 5] = np.nan
        for fn in (bm.recover_joints, bm.mirror_features, bm.split_parts):
            with self.assertRaisesRegex(ValueError, "(?i)nan|finite"):
                fn(F)
        s = bm.Stats()
        with self.assertRaises(ValueError):
            s.add(F)

    def test_missing_file(self):
        with self.assertRaisesRegex(FileNotFoundError, "nope.npy"):
            bm.read_records(self.path("nope.npy"))
        with self.assertRaises(FileNotFoundError):
            bm.load_stats(self.path("a.npy"), self.path("b.npy"))
        with self.assertRaises(FileNotFoundError):
            bm.import_bvh(self.path("x.bvh"))

    def test_corrupt_stream(self):
        u.tool("motion-features", S, "-o", self.path("s.bipo"))
        with open(self.path("s.bipo"), "rb") as f:
            raw = f.read()
        with self.assertRaisesRegex(ValueError, "record"):
            bm.read_records(raw[: len(raw) // 2])
        bad = bytearray(raw)
        bad[len(raw) // 2] ^= 0xFF
        with self.assertRaises(ValueError):
            bm.read_records(bytes(bad))
        with open(self.path("bad.bipo"), "wb") as f:
            f.write(raw[:-7])
        with self.assertRaisesRegex(ValueError, "bad.bipo"):
            bm.read_records(self.path("bad.bipo"))

    def test_non_contiguous_and_lists(self):
        J = load("new_joints", "012314")
        Jf = np.asfortranarray(J)
        self.assertBytesEqual(bm.extract_features(Jf), bm.extract_features(J))
        self.assertBytesEqual(bm.extract_features(J[::2]), bm.extract_features(np.ascontiguousarray(J[::2])))


def long_clip():
    return np.concatenate([load("new_joints", c) for c in u.SAMPLE_IDS] * 200)  # about 100,000 frames


class Gil(unittest.TestCase):
    def test_python_runs_while_extract_features_runs(self):
        J, done, n = long_clip(), [], 0
        t = threading.Thread(target=lambda: (bm.extract_features(J), bm.extract_features(J), done.append(1)))
        t.start()
        while not done:
            n += 1
        t.join()
        self.assertGreater(n, 10000)  # with the GIL held the loop would barely run

    @unittest.skipIf((os.cpu_count() or 1) < 2, "needs 2 cores")
    def test_two_threads_run_in_parallel(self):
        J = long_clip()
        bm.extract_features(J)  # warm up
        ratios = []
        for _ in range(3):  # the best of three, against noise from other jobs on the machine
            t0 = time.perf_counter()
            bm.extract_features(J)
            bm.extract_features(J)
            serial = time.perf_counter() - t0
            threads = [threading.Thread(target=bm.extract_features, args=(J,)) for _ in range(2)]
            t0 = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            parallel = time.perf_counter() - t0
            ratios.append(parallel / serial)
            print(f"two extract_features calls on {len(J)} frames: serial {serial:.3f} s, "
                  f"two threads {parallel:.3f} s ({parallel / serial:.2f}x)")
        busy = os.getloadavg()[0] > (os.cpu_count() or 1) - 0.5
        if min(ratios) >= 0.8 and busy:
            self.skipTest(f"the machine is busy (load {os.getloadavg()[0]:.1f}): best ratio {min(ratios):.2f}")
        self.assertLess(min(ratios), 0.8)


if __name__ == "__main__":
    u.main()
