#!/usr/bin/env python3
"""Writes the seed corpora of the fuzz targets under fuzz/corpus/<target>/ (a few KB each).

Usage: fuzz/make_seeds.py [TOOLS_DIR]   (TOOLS_DIR: built motion-* tools, default build/bin)

BVH, HDF5 pack and record seeds come from our tools (motion-synth, motion-export, motion-pack);
safetensors seeds copy the layout of write_safetensors with the metadata of a tokenizer file that
we wrote (models/tokenizer.tok when present); npz, pickle, .pth and CLIP vocabulary seeds are
written here with the standard library only (NumPy's .npy layout, pickle protocols 2 and 4,
torch.save()'s zip layout, gzip), so the script needs neither NumPy nor torch.
"""
import gzip
import io
import json
import os
import pickle
import struct
import subprocess
import sys
import tempfile
import types
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
TOOLS = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build", "bin")


def out(target, name, data):
    d = os.path.join(HERE, "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def tool(name, *args, stdin=None):
    return subprocess.run([os.path.join(TOOLS, name), *args], input=stdin, check=True,
                          stdout=subprocess.PIPE).stdout


# ---- .npy / .npz -------------------------------------------------------------------------------
def npy(descr, shape, raw):
    h = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (
        descr, "(" + "".join("%d," % s for s in shape) + ")" if len(shape) != 1 else "(%d,)" % shape[0])
    if not shape:
        h = "{'descr': '%s', 'fortran_order': False, 'shape': (), }" % descr
    while (10 + len(h) + 1) % 64:
        h += " "
    h += "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h.encode() + raw


def f64(shape, seed=0.1):
    n = 1
    for s in shape:
        n *= s
    return npy("<f8", shape, struct.pack("<%dd" % n, *[seed * i for i in range(n)]))


def npz(entries, compressed=False):
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w", zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED) as z:
        for k, v in entries:
            z.writestr(k + ".npy", v)
    return b.getvalue()


def u_scalar(s):
    return npy("<U%d" % len(s), (), s.encode("utf-32-le"))


def npz_seeds():
    T = 3
    seq = [("poses", f64((T, 156))), ("trans", f64((T, 3))), ("betas", f64((16,))),
           ("mocap_framerate", f64(())), ("gender", u_scalar("male"))]
    out("npz", "amass_seq.npz", npz(seq))
    out("npz", "amass_seq_deflate.npz", npz(seq, compressed=True))
    out("npz", "amass_shape.npz", npz([("betas", f64((16,))), ("gender", u_scalar("female"))]))
    V, J = 6, 52
    kin = struct.pack("<%dq" % (2 * J), *([-1] + list(range(J - 1)) + list(range(J))))
    body = [("J_regressor", f64((J, V), 0.01)), ("v_template", f64((V, 3))),
            ("shapedirs", f64((V, 3, 10), 0.001)), ("kintree_table", npy("<i8", (2, J), kin))]
    out("npz", "body_model.npz", npz(body))


# ---- pickles -----------------------------------------------------------------------------------
def glove_seeds():
    words = ["unk", "sos", "eos", "walk", "left", "person", "forward", "wave"]
    out("glove", "words_p2.pkl", pickle.dumps(words, protocol=2))
    out("glove", "words_p4.pkl", pickle.dumps(words, protocol=4))
    out("glove", "idx_p2.pkl", pickle.dumps({w: i for i, w in enumerate(words)}, protocol=2))
    out("glove", "idx_p4.pkl", pickle.dumps({w: i for i, w in enumerate(words)}, protocol=4))


# ---- torch.save() zip --------------------------------------------------------------------------
def torch_pickle(tensors):
    """data.pkl as torch.save writes it: an OrderedDict of _rebuild_tensor_v2 calls whose storages
    are persistent ids ('storage', torch.FloatStorage, key, 'cpu', numel). Fake modules stand in
    for torch so that pickle emits the same GLOBAL opcodes."""
    torch_mod = types.ModuleType("torch")
    utils_mod = types.ModuleType("torch._utils")
    sys.modules["torch"], sys.modules["torch._utils"] = torch_mod, utils_mod

    class Storage:
        def __init__(self, type_name, key, numel):
            self.type_name, self.key, self.numel = type_name, key, numel

    def make_type(name):
        t = type(name, (), {})
        t.__module__ = "torch"
        setattr(torch_mod, name, t)
        return t

    def _rebuild_tensor_v2(*a):
        pass

    def _rebuild_parameter(*a):
        pass
    for fn in (_rebuild_tensor_v2, _rebuild_parameter):
        fn.__module__, fn.__qualname__ = "torch._utils", fn.__name__
    utils_mod._rebuild_tensor_v2 = _rebuild_tensor_v2
    utils_mod._rebuild_parameter = _rebuild_parameter

    class Tensor:
        def __init__(self, st, off, size, stride, param):
            self.a = (st, off, size, stride, False, __import__("collections").OrderedDict())
            self.param = param

        def __reduce__(self):
            if self.param:
                inner = Tensor(*self.a[:4], False)
                return (_rebuild_parameter, (inner, True, __import__("collections").OrderedDict()))
            return (_rebuild_tensor_v2, self.a)

    class P(pickle.Pickler):
        def persistent_id(self, obj):
            if isinstance(obj, Storage):
                return ("storage", make_type(obj.type_name), obj.key, "cpu", obj.numel)
            return None

    import collections
    sd = collections.OrderedDict()
    for name, (type_name, key, numel, off, size, stride, param) in tensors.items():
        sd[name] = Tensor(Storage(type_name, key, numel), off, size, stride, param)
    b = io.BytesIO()
    P(b, protocol=2).dump(sd)
    del sys.modules["torch"], sys.modules["torch._utils"]
    return b.getvalue()


def pth(pkl, storages, wrap=None, archive="archive"):
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w", zipfile.ZIP_STORED) as z:
        z.writestr(archive + "/data.pkl", pkl)
        z.writestr(archive + "/byteorder", "little")
        for k, v in storages.items():
            z.writestr(archive + "/data/" + k, v)
        z.writestr(archive + "/version", "3\n")
    return b.getvalue()


def torch_seeds():
    floats = struct.pack("<12f", *[0.5 * i for i in range(12)])
    t1 = {"w": ("FloatStorage", "0", 12, 0, (3, 4), (4, 1), True),
          "b": ("FloatStorage", "0", 12, 8, (4,), (1,), False),
          "n": ("LongStorage", "1", 2, 0, (2,), (1,), False)}
    pkl1 = torch_pickle(t1)
    longs = struct.pack("<2q", 7, 9)
    out("torch_pickle", "state_dict.pkl", pkl1)
    out("torch_checkpoint", "state_dict.pth", pth(pkl1, {"0": floats, "1": longs}))
    t2 = {"h": ("HalfStorage", "0", 6, 0, (2, 3), (1, 2), False),
          "e": ("FloatStorage", "1", 0, 0, (0, 5), (5, 1), False)}
    pkl2 = torch_pickle(t2)
    out("torch_pickle", "half_transposed.pkl", pkl2)
    out("torch_checkpoint", "half_transposed.pth", pth(pkl2, {"0": b"\0\x3c" * 6, "1": b""}))
    # {'net': state_dict}, as the official BiPO files.
    sd_net = torch_pickle_net(t1)
    out("torch_pickle", "net_wrapped.pkl", sd_net)
    out("torch_checkpoint", "net_wrapped.pth", pth(sd_net, {"0": floats, "1": longs}, archive="vq"))


def torch_pickle_net(tensors):
    # {'net': OrderedDict(...)}: pickle the inner dict, then splice it into a protocol-2 dict.
    inner = torch_pickle(tensors)
    assert inner[:2] == b"\x80\x02" and inner[-1:] == b"."
    return b"\x80\x02}q\x00X\x03\x00\x00\x00netq\x01" + inner[2:-1] + b"s."


# ---- safetensors -------------------------------------------------------------------------------
def safetensors(tensors, metadata):
    header = {}
    if metadata:
        header["__metadata__"] = metadata
    data = b""
    for name in sorted(tensors):
        dtype, shape, raw = tensors[name]
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    h = json.dumps(header, separators=(",", ":"), sort_keys=True)
    while len(h) % 8:
        h += " "
    return struct.pack("<Q", len(h)) + h.encode() + data


def safetensors_seeds():
    meta = {"format": "bipo-tokenizer", "version": "1", "hash": "0123456789abcdef",
            "config": '{"feature_dim":263,"fps":20.0,"layout":"t2m","vq":{"depth":3}}', "train": "{}"}
    tok = os.path.join(ROOT, "models", "tokenizer.tok")
    if not os.path.exists(tok):
        tok = "/work/main/models/tokenizer.tok"
    if os.path.exists(tok):
        with open(tok, "rb") as f:
            n = struct.unpack("<Q", f.read(8))[0]
            meta = json.loads(f.read(n))["__metadata__"]
    t = {"norm.mean": ("F32", [4], struct.pack("<4f", 0, 1, 2, 3)),
         "norm.std": ("F32", [4], struct.pack("<4f", 1, 1, 1, 1)),
         "codes": ("I64", [2, 1], struct.pack("<2q", 5, 6)),
         "half": ("BF16", [2], b"\x80\x3f\x00\x40"),
         "empty": ("U8", [0, 3], b"")}
    out("safetensors", "tokenizer_like.safetensors", safetensors(t, meta))
    out("safetensors", "no_metadata.safetensors", safetensors({"x": ("F64", [1], struct.pack("<d", 1.5))}, {}))
    out("safetensors", "model_meta.safetensors",
        safetensors({"w": ("F16", [2, 2], b"\0\x3c" * 4)},
                    {"format": "bipo-model", "version": "1", "tokenizer": "0123456789abcdef",
                     "text_encoder": "builtin", "tokenizer_file": "tokenizer.tok"}))


# ---- CLIP vocabulary ---------------------------------------------------------------------------
def clip_seeds():
    merges = ["t h", "i n", "th e</w>", "a n", "r e", "a r", "e r", "th e", "in g</w>", "o u"]
    text = "#version: 0.2\n" + "\n".join(merges) + "\n"
    out("clip_vocab", "merges.txt.gz", gzip.compress(text.encode(), mtime=0))
    out("clip_vocab", "header_only.txt.gz", gzip.compress(b"#version: 0.2\n", mtime=0))
    # Two gzip members, as `cat a.gz b.gz` makes: gzread reads both.
    out("clip_vocab", "two_members.txt.gz",
        gzip.compress(b"#version: 0.2\nt h\n", mtime=0) + gzip.compress(b"i n\nr e\n", mtime=0))


def clip_text_seeds():
    out("clip_text", "entities.txt", b"a person walks forward &amp; waves their hands.")
    out("clip_text", "mojibake.txt", b"the person \xc3\xa2\xe2\x82\xac\xe2\x84\xa2s arm swings")
    out("clip_text", "unicode.txt", b"A MAN \xc4\xb0S JUMPING\xe2\x80\x94TWICE!!  \t\n"
        b"<|startoftext|>caf\xc3\xa9 \xce\xa3\xce\xa3")
    out("clip_text", "contractions.txt", b"someone's turning left, then it's done &lt;3 &notit; &#x1F600;")


# ---- our tools: BVH, HDF5 pack, record headers ---------------------------------------------------
def tool_seeds():
    walk = tool("motion-synth", "--family", "walk", "--seconds", "2", "--seed", "1", "-q")
    with tempfile.TemporaryDirectory() as d:
        for name, args in [("walk_m_yup.bvh", []), ("walk_cm_zup.bvh", ["--units", "cm", "--axis", "z-up"]),
                           ("walk_first_frame.bvh", ["--rest-pose", "first-frame", "--in-place"])]:
            p = os.path.join(d, name)
            tool("motion-export", "--fps", "4", *args, "-o", p, "-", stdin=walk)
            with open(p, "rb") as f:
                out("bvh", name, f.read())
        # A dataset folder of two short clips -> motion-pack.
        ds = os.path.join(d, "ds")
        os.makedirs(os.path.join(ds, "new_joint_vecs"))
        os.makedirs(os.path.join(ds, "texts"))
        D = 263
        for k, T in [("000001", 2), ("000002", 3)]:
            raw = struct.pack("<%df" % (T * D), *[0.01 * (i % 97) for i in range(T * D)])
            with open(os.path.join(ds, "new_joint_vecs", k + ".npy"), "wb") as f:
                f.write(npy("<f4", (T, D), raw))
            with open(os.path.join(ds, "texts", k + ".txt"), "w") as f:
                f.write("a person walks forward.#a/DET person/NOUN walk/VERB forward/ADV#0.0#0.0\n")
        for s, ids in [("train", ["000001"]), ("test", ["000002"]), ("all", ["000001", "000002"])]:
            with open(os.path.join(ds, s + ".txt"), "w") as f:
                f.write("\n".join(ids) + "\n")
        p = os.path.join(d, "pack.h5")
        tool("motion-pack", ds, "-o", p, "--log-level", "quiet")
        with open(p, "rb") as f:
            out("h5pack", "two_clips.h5", f.read())
    # Record headers: the JSON that our writer puts before each payload.
    def headers(stream):
        i, hs = 16, []
        while stream[i:i + 4] == b"BREC":
            jl, pl = struct.unpack("<IQ", stream[i + 4:i + 16])
            hs.append(stream[i + 24:i + 24 + jl])
            i += 24 + jl + pl
        return hs
    feats = tool("motion-features", stdin=walk)
    for name, s in [("joints", walk), ("features", feats)]:
        for k, h in enumerate(headers(s)):
            out("record_meta", "%s_%d.json" % (name, k), h)
    j = json.loads(headers(feats)[0])
    j["meta"]["edits"] = [{"frames": [2, 9], "parts": ["L_Leg", "R_Arm"]}, {"frames": [0, 1]}]
    j["meta"]["tokenizer"] = "0123456789abcdef"
    out("record_meta", "features_edits.json", json.dumps(j).encode())


# The zip target reads any archive: the .pth and .npz seeds.
def zip_seeds():
    for t in ("torch_checkpoint", "npz"):
        d = os.path.join(HERE, "corpus", t)
        for n in sorted(os.listdir(d)):
            with open(os.path.join(d, n), "rb") as f:
                out("zip", n, f.read())


# The config strings of the shipped tokenizer and model (their safetensors __metadata__), and the
# official option names of both configurations (the parity config.json layout, written here).
def model_config_seeds():
    for name, f in [("tokenizer", "tokenizer.tok"), ("bipo", "bipo.safetensors")]:
        with open(os.path.join(ROOT, "models", f), "rb") as fh:
            n = struct.unpack("<Q", fh.read(8))[0]
            meta = json.loads(fh.read(n)).get("__metadata__", {})
        out("model_config", name + "_config.json", meta["config"].encode())
    parts = {"Root": 7, "R_Leg": 50, "L_Leg": 50, "Backbone": 60, "R_Arm": 60, "L_Arm": 60}
    width = {k: (64 if k == "Root" else 128) for k in parts}
    official = {"parts_input_dim": parts, "parts_hidden_dim": width, "parts_code_dim": width,
                "parts_output_dim": width, "parts_code_nb": {k: 512 for k in parts}, "down_t": 2,
                "stride_t": 2, "depth": 3, "dilation_growth_rate": 3, "activation": "relu",
                "norm": None, "quantizer": "ema_reset",
                "trans": {"clip_dim": 512, "block_size": 51, "num_layers": 14, "n_head": 16,
                          "drop_out_rate": 0.1, "fc_rate": 4, "use_fuse": True, "fuse_ver": "V1_3",
                          "alpha": 1.0, "num_mlp_layers": 3,
                          "parts_embed_dim": {k: 256 for k in parts},
                          "parts_code_nb": {k: 512 for k in parts}}}
    out("model_config", "official_config.json", json.dumps(official).encode())


# Caption files: those of a motion-synth dataset (our writer), and the layouts that HumanML3D's
# texts/ use (NaN start/end, a time window, a CRLF line, an empty line).
def caption_seeds():
    with tempfile.TemporaryDirectory() as d:
        tool("motion-synth", "--small", "-q", "--no-pack", "-o", os.path.join(d, "ds"))
        texts = os.path.join(d, "ds", "texts")
        for n in sorted(os.listdir(texts))[:4]:
            with open(os.path.join(texts, n), "rb") as f:
                out("captions", "synth_" + n, f.read())
    out("captions", "layouts.txt",
        b"a man kicks with his left leg.#a/DET man/NOUN kick/VERB with/ADP his/DET left/ADJ leg/NOUN#0.0#0.0\n"
        b"a person jumps#a/DET person/NOUN jump/VERB#nan#nan\r\n\n"
        b"the person turns around.#the/DET person/NOUN turn/VERB around/ADV#1.5#4.25\n")


def csv_seeds():
    # The layouts of the training logs (log.csv of motion-train-vq / -bipo) that motion-plot reads.
    out("csv", "train_bipo_log.csv",
        b"iteration,lr,loss,loss_ar,loss_bi,val_loss,val_ar,val_bi\n"
        b"1,0.001,12.5,6.25,6.25,nan,nan,nan\n2,0.001,11.75,6,5.75,nan,nan,nan\n"
        b"500,0.001,8.5,4.25,4.25,9.125,4.5,4.625\n")
    out("csv", "crlf_gaps.csv", b"iteration, val_mpjpe_mm\r\n1,\r\n\r\n250, 70.3079\r\n251,NaN\r\n300,1e3\r\n")
    out("csv", "numbers.csv", b"a,b,c\n-0,inf,-1.7976931348623157e+308\n4.9406564584124654e-324,1E-3,+5\n")


npz_seeds()
csv_seeds()
model_config_seeds()
caption_seeds()
glove_seeds()
torch_seeds()
safetensors_seeds()
clip_seeds()
clip_text_seeds()
tool_seeds()
zip_seeds()
