// The BiPO model: the tokenizer, generation (bipo::Generator) and editing (bipo::Editor), with the
// motion-generate / motion-edit defaults, so that the same seed gives the same bytes.
#include <pybind11/stl.h>

#include <optional>

#include "arrays.h"
#include "bipo/device.h"
#include "bipo/editor.h"
#include "bipo/error.h"
#include "bipo/generate.h"
#include "bipo/generator.h"
#include "bipo/model.h"
#include "bipo/token_io.h"
#include "bipo/token_records.h"
#include "bipo/tokenizer.h"
#include "common.h"
#include "motion/stream/record_stream.h"

namespace bipo_py {
namespace {

using motion::Record;

std::string model_file(const py::object& path, const std::string& fallback) {
  if (path.is_none()) return fallback;
  const std::string p = path_str(path);
  require_exists(p);
  return p;
}

py::object record_payload(const Record& r) { return npy_to_numpy(r.payload); }

class PyTokenizer {
 public:
  PyTokenizer(const py::object& path, const std::string& device) {
    const std::string p = model_file(path, bipo::default_tokenizer_path());
    py::gil_scoped_release nogil;
    if (path.is_none()) require_exists(p);
    tok_ = std::make_shared<bipo::Tokenizer>(bipo::Tokenizer::load(p, bipo::parse_device(device)));
  }
  // The path motion-tokenize takes (RecordTokenizer), so that a clip gives the tool's tokens.
  py::array encode(const py::handle& features) const {
    Record r = Record::features("", to_array<float>(as_array(features), "features"));
    std::vector<Record> out;
    {
      py::gil_scoped_release nogil;
      bipo::RecordTokenizer enc(*tok_);
      out = enc.add(std::move(r), "features");
      for (auto& x : enc.finish()) out.push_back(std::move(x));
    }
    return to_numpy(out.at(0).ints());
  }
  py::array decode(const py::handle& tokens) const {
    const py::array a = as_array(tokens);
    if (a.dtype().kind() != 'i' && a.dtype().kind() != 'u')
      throw bipo::Error("tokens: expected an integer array [6, L], got " + dtype_str(a));
    Record r = motion::record_from_npy(numpy_to_npy(a, "tokens"), "", "tokens");
    if (r.kind != motion::RecordKind::kTokens)
      throw bipo::Error("tokens: expected [6, L], got " + motion::shape_str(r.payload.shape));
    r.meta["tokenizer"] = tok_->hash();
    std::vector<Record> out;
    {
      py::gil_scoped_release nogil;
      bipo::RecordDetokenizer dec(*tok_);
      out = dec.add(std::move(r), "tokens");
      for (auto& x : dec.finish()) out.push_back(std::move(x));
    }
    return to_numpy(out.at(0).floats());
  }
  const bipo::Tokenizer& tok() const { return *tok_; }

 private:
  std::shared_ptr<bipo::Tokenizer> tok_;
};

bipo::SampleOptions sample_options(bool refine, bool greedy, double temperature, int64_t top_k) {
  bipo::SampleOptions s;
  s.refine = refine;
  s.greedy = greedy;
  s.temperature = temperature;
  s.top_k = top_k;
  return s;
}

class PyModel {
 public:
  PyModel(const py::object& path, const py::object& tokenizer, const std::string& text_encoder) {
    const std::string p = model_file(path, bipo::default_model_path());
    const std::string t = tokenizer.is_none() ? "" : model_file(tokenizer, "");
    py::gil_scoped_release nogil;
    if (path.is_none()) require_exists(p);
    bipo::keep_freed_memory();  // as the tools do (app::load_model)
    model_ = bipo::load_model(p, t, true);
    // Made once here, not on first use, so that threads sharing a Model do not race on it.
    text_ = model_.make_text_encoder(text_encoder, "", "cpu");
  }

  const std::shared_ptr<bipo::TextEncoder>& encoder() const { return text_; }

  py::list generate(const py::object& texts, uint64_t seed, std::optional<int64_t> length,
                    bool refine, int64_t samples, int64_t batch, bool greedy, double temperature,
                    int64_t top_k, const std::string& output, bool records) {
    std::vector<std::string> ts;
    if (py::isinstance<py::str>(texts))
      ts.push_back(texts.cast<std::string>());
    else
      ts = texts.cast<std::vector<std::string>>();
    if (length && (*length < 4 || *length > 200))
      throw bipo::Error("length: expected 4..200 frames, got " + std::to_string(*length));
    std::vector<bipo::Prompt> prompts;
    for (const auto& t : ts) {  // named as motion-generate names --text prompts
      bipo::check_prompt(t);
      char name[32];
      std::snprintf(name, sizeof name, "gen%04zu", prompts.size());
      prompts.push_back({name, t, length.value_or(0)});
    }
    if (prompts.empty()) throw bipo::Error("no prompt: give one text or a list of texts");
    bipo::GeneratorOptions go;
    go.sample = sample_options(refine, greedy, temperature, top_k);
    go.seed = seed;
    go.samples = samples;
    go.batch = batch;
    go.output = bipo::parse_motion_output(output);
    std::vector<Record> out;
    {
      py::gil_scoped_release nogil;
      const bipo::Generator gen(model_, encoder(), go);
      out = gen.generate(prompts);
    }
    return to_list(std::move(out), records);
  }

  py::object edit(const py::object& motion_in, const std::optional<std::string>& task,
                  const std::optional<std::vector<std::pair<int64_t, int64_t>>>& frames,
                  const std::vector<std::string>& parts, const std::string& text, uint64_t seed,
                  int crossfade, bool allow_length_change, bool refine, bool greedy,
                  double temperature, int64_t top_k, const std::string& output, int64_t batch) {
    bipo::EditorOptions eo;
    if (task) eo.task = bipo::parse_edit_task(*task);
    if (frames) eo.frames = *frames;
    eo.parts = parts;
    eo.text = text;
    eo.seed = seed;
    eo.crossfade = crossfade;
    eo.allow_length_change = allow_length_change;
    eo.sample = sample_options(refine, greedy, temperature, top_k);
    eo.output = bipo::parse_motion_output(output);
    eo.batch = batch;
    eo.validate();

    // A Record, an array (features [T, 263], joints [T, 22, 3], tokens [6, L]), or a list of them.
    bool single = false, as_records = false;
    std::vector<Record> in;
    auto add_one = [&](const py::handle& h) {
      if (py::isinstance<Record>(h)) {
        in.push_back(h.cast<Record>());
        as_records = true;
      } else {
        const py::array a = as_array(h);
        in.push_back(motion::record_from_npy(numpy_to_npy(a, "motion"), "", "motion"));
        if (in.back().kind == motion::RecordKind::kTokens)
          in.back().meta["tokenizer"] = model_.tokenizer_hash();
      }
    };
    if (py::isinstance<Record>(motion_in) || py::isinstance<py::array>(motion_in)) {
      single = true;
      add_one(motion_in);
    } else {
      for (const auto& h : py::reinterpret_borrow<py::iterable>(motion_in)) add_one(h);
    }
    std::vector<Record> out;
    {
      py::gil_scoped_release nogil;
      bipo::Editor editor(model_, encoder(), eo);
      for (size_t i = 0; i < in.size(); ++i) {
        const std::string what = in[i].name.empty()
                                     ? "record " + std::to_string(i)
                                     : "record " + std::to_string(i) + " ('" + in[i].name + "')";
        for (auto& r : editor.add(std::move(in[i]), what)) out.push_back(std::move(r));
      }
      for (auto& r : editor.finish()) out.push_back(std::move(r));
    }
    py::list l = to_list(std::move(out), as_records);
    return single ? l[0] : py::object(l);
  }

  const bipo::Model& model() const { return model_; }

 private:
  static py::list to_list(std::vector<Record>&& rs, bool records) {
    py::list l;
    for (auto& r : rs) l.append(records ? py::cast(std::move(r)) : record_payload(r));
    return l;
  }
  bipo::Model model_;
  std::shared_ptr<bipo::TextEncoder> text_;
};

}  // namespace

void bind_model(py::module_& m) {
  m.def("default_model_path", &bipo::default_model_path,
        "models/bipo.safetensors (or under $BIPO_MODELS_DIR).");
  m.def("default_tokenizer_path", &bipo::default_tokenizer_path,
        "models/tokenizer.tok (or under $BIPO_MODELS_DIR).");
  m.def("set_threads", &bipo::set_torch_threads, py::arg("n"),
        "Torch worker threads (the tools' --threads; 0 = all cores). Returns the count in use.");

  py::class_<PyTokenizer>(m, "Tokenizer",
                          R"(The motion tokenizer (six part VQ-VAEs and their Mean/Std).

    Tokenizer(path=None, device="cpu")   # None: the shipped models/tokenizer.tok)")
      .def(py::init<const py::object&, const std::string&>(), py::arg("path") = py::none(),
           py::arg("device") = "cpu")
      .def(
          "encode", &PyTokenizer::encode, py::arg("features"),
          R"(Unnormalized features [T, 263] (T >= 4) -> tokens [6, T // 4] int32, as motion-tokenize.)")
      .def("decode", &PyTokenizer::decode, py::arg("tokens"),
           R"(Tokens [6, L] -> unnormalized features [4 L, 263] float32, as motion-detokenize.)")
      .def_property_readonly(
          "hash", [](const PyTokenizer& t) { return t.tok().hash(); },
          "The content hash token records carry in meta['tokenizer'].")
      .def_property_readonly("frames_per_token",
                             [](const PyTokenizer& t) { return t.tok().frames_per_token(); })
      .def_property_readonly("mean",
                             [](const PyTokenizer& t) {
                               return to_numpy(motion::FloatArray(t.tok().normalizer().mean));
                             })
      .def_property_readonly("std", [](const PyTokenizer& t) {
        return to_numpy(motion::FloatArray(t.tok().normalizer().std));
      });

  py::class_<PyModel>(m, "Model", R"(A BiPO model: the transformer, its tokenizer and text encoder.

    Model(path=None, tokenizer=None, text_encoder="")
path None loads the shipped models/bipo.safetensors; tokenizer None the one the model records;
text_encoder "" the one it was trained with (else builtin, builtin:PATH, clip:PATH, ...).)")
      .def(py::init<const py::object&, const py::object&, const std::string&>(),
           py::arg("path") = py::none(), py::arg("tokenizer") = py::none(),
           py::arg("text_encoder") = "")
      .def("generate", &PyModel::generate, py::arg("texts"), py::arg("seed") = 0,
           py::arg("length") = py::none(), py::arg("refine") = true, py::arg("samples") = 1,
           py::arg("batch") = 32, py::arg("greedy") = false, py::arg("temperature") = 1.0,
           py::arg("top_k") = 0, py::arg("output") = "features", py::arg("records") = false,
           R"(Text -> motions with bipo::Generator, as motion-generate --text T1 --text T2 ...:
one motion per text and sample, in order. texts: a str or a list of str; length: frames (4..200)
or None (the model's END); output: "features" (unnormalized [4 L, 263] float32), "joints"
([4 L, 22, 3]) or "tokens" ([6, L] int32). Returns a list of arrays, or of Record with
records=True (named gen0000, ..., with the caption and meta). Batch b samples with
seed * 1000003 + b, so the same seed, texts, samples and batch give the tool's bytes.)")
      .def(
          "edit", &PyModel::edit, py::arg("motion"), py::arg("task") = py::none(),
          py::arg("frames") = py::none(), py::arg("parts") = std::vector<std::string>{},
          py::arg("text") = "", py::arg("seed") = 0, py::arg("crossfade") = 4,
          py::arg("allow_length_change") = false, py::arg("refine") = true,
          py::arg("greedy") = false, py::arg("temperature") = 1.0, py::arg("top_k") = 0,
          py::arg("output") = "features", py::arg("batch") = 32,
          R"(Edits motion with bipo::Editor, as motion-edit. motion: a Record, an array (unnormalized
features [T, 263], joints [T, 22, 3] or tokens [6, L]) or a list of them. Exactly one of
task ("inpaint", "outpaint", "prefix", "suffix") and frames ([(a, b), ...] half-open windows).
parts: the parts to regenerate (part_names(); [] = all); text: the caption of the edit ("" =
each record's first caption, so arrays need one). Returns what it was given: an array (or a
Record, with meta['edits']) or a list of them.)")
      .def_property_readonly("path", [](const PyModel& m) { return m.model().path; })
      .def_property_readonly("tokenizer_hash",
                             [](const PyModel& m) { return m.model().tokenizer_hash(); });
}

}  // namespace bipo_py
