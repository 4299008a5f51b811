#include "bipo/editor.h"

#include <fmt/format.h>

#include <algorithm>

#include "bipo/error.h"
#include "bipo/generator.h"
#include "bipo/token_io.h"
#include "motion/core/features.h"
#include "motion/core/splice.h"
#include "motion/io/npy.h"

namespace bipo {
namespace {

motion::Array<int32_t> to_codes(const torch::Tensor& t) {  // [6, M] int64 -> int32 array
  const auto c = t.to(torch::kInt).contiguous();
  motion::Array<int32_t> a({c.size(0), c.size(1)});
  std::copy(c.data_ptr<int32_t>(), c.data_ptr<int32_t>() + c.numel(), a.ptr());
  return a;
}

}  // namespace

MotionOutput parse_motion_output(const std::string& name) {
  if (name == "features") return MotionOutput::kFeatures;
  if (name == "joints") return MotionOutput::kJoints;
  if (name == "tokens") return MotionOutput::kTokens;
  throw Error(fmt::format("unknown output '{}' (expected features, joints or tokens)", name));
}

motion::Record decoded_record(const motion::Record& source, const motion::FloatArray& features,
                              MotionOutput output) {
  if (output == MotionOutput::kTokens) throw Error("decoded_record: the output must be features or joints");
  motion::Record rec = output == MotionOutput::kJoints
                           ? motion::Record::joints(source.name, motion::recover_joints(features))
                           : motion::Record::features(source.name, features);
  rec.fps = source.fps;
  rec.captions = source.captions;
  rec.meta = source.meta;
  rec.meta.erase("n_frames");
  return rec;
}

torch::Tensor read_condition_rows(const std::string& path, int64_t dim) {
  const auto a = motion::read_npy_f32(path);
  if (a.ndim() != 2 || a.dim(0) < 1 || (dim > 0 && a.dim(1) != dim))
    throw Error(fmt::format("'{}': conditions must be (N, {}), got {}", path, dim > 0 ? std::to_string(dim) : "D",
                            motion::shape_str(a.shape)));
  return torch::from_blob(const_cast<float*>(a.ptr()), {a.dim(0), a.dim(1)}, torch::kFloat).clone();
}

void EditorOptions::validate() const {
  if (task.has_value() == !frames.empty())
    throw Error("edit: give exactly one of a task (inpaint, outpaint, prefix, suffix) and frame windows");
  for (const auto& p : parts) part_index(p);
  if (allow_length_change && task != EditTask::kPrefix)
    throw Error("--allow-length-change works with --prefix only");
  if (crossfade < 0 || crossfade > 200) throw Error(fmt::format("edit: crossfade {} is not in 0..200", crossfade));
  if (batch < 1) throw Error(fmt::format("edit: batch {} is not >= 1", batch));
  if (!text.empty()) check_prompt(text);
}

Editor::Editor(Model model, std::shared_ptr<TextEncoder> text, EditorOptions options)
    : model_(std::move(model)), text_(std::move(text)), opts_(std::move(options)) {
  opts_.validate();
  for (const auto& p : opts_.parts) part_ids_.push_back(part_index(p));
  const int64_t clip_dim = model_.transformer->config().clip_dim;
  if (opts_.conditions.defined()) {
    if (opts_.conditions.dim() != 2 || opts_.conditions.size(1) != clip_dim)
      throw Error(fmt::format("'{}': conditions must be (N, {}), got {}", opts_.conditions_name, clip_dim,
                              motion::shape_str(opts_.conditions.sizes().vec())));
  } else if (!text_) {
    throw Error("edit: a text encoder or condition rows are needed");
  }
  if (opts_.output != MotionOutput::kTokens && !model_.tokenizer)
    throw Error(fmt::format("decoding the edit needs the model's tokenizer: no tokenizer beside '{}' "
                            "(give --tokenizer FILE.tok)", model_.path));
}

std::vector<motion::Record> Editor::add(motion::Record r, const std::string& what) {
  const int64_t index = n_added_++;
  if (r.kind == motion::RecordKind::kTokens) {
    model_.check_tokens(r, what);
  } else if (r.kind != motion::RecordKind::kFeatures && r.kind != motion::RecordKind::kJoints) {
    throw Error(fmt::format("{}: expected token, feature or joint records, got {}", what,
                            motion::record_kind_name(r.kind)));
  }
  try {
    Item it;
    if (r.kind == motion::RecordKind::kTokens) {
      it.request.tokens = tokens_from_record(r);
      it.n_frames = kFramesPerToken * it.request.tokens.size(1);
    } else {
      if (!model_.tokenizer)
        throw Error(fmt::format("editing features needs the model's tokenizer: no tokenizer beside '{}' "
                                "(give --tokenizer FILE.tok)", model_.path));
      if (r.meta.value("normalized", false))
        throw Error("features are normalized; give unnormalized features (motion-norm --inverse)");
      // Joints are edited as their features (motion-features), which the output then keeps.
      it.original = r.kind == motion::RecordKind::kJoints ? motion::extract_features(r.floats()) : r.floats();
      const int64_t D = model_.tokenizer->normalizer().dim();
      if (it.original.ndim() != 2 || it.original.dim(1) != D || it.original.dim(0) < 4)
        throw Error(fmt::format("expected features [T >= 4, {}], got {}", D, motion::shape_str(it.original.shape)));
      const auto codes = model_.tokenizer->tokenize(it.original);  // [6, T / 4]
      it.request.tokens =
          torch::from_blob(const_cast<int32_t*>(codes.ptr()), {codes.dim(0), codes.dim(1)}, torch::kInt)
              .to(torch::kLong);
      it.features_in = true;
      it.n_frames = it.original.dim(0);
    }
    const int64_t M = it.request.tokens.size(1);
    if (!opts_.frames.empty()) {
      for (auto [a, b] : opts_.frames) it.request.windows.push_back(frames_to_tokens(a, b, it.n_frames));
    } else {
      it.request.windows = task_windows(*opts_.task, M);
    }
    it.request.parts = part_ids_;
    it.request.allow_length_change = opts_.allow_length_change;
    it.request.validate(model_.transformer->config());
    const auto& text = opts_.text;
    if (opts_.conditions.defined()) {
      const int64_t row = opts_.conditions.size(0) == 1 ? 0 : opts_.first_index + index;
      if (row >= opts_.conditions.size(0))
        throw Error(fmt::format("no condition row {} in '{}' ({} rows)", row, opts_.conditions_name,
                                opts_.conditions.size(0)));
      it.condition = opts_.conditions[row];
      it.caption = text.empty() && !r.captions.empty() ? r.captions[0] : text;
    } else {
      if (text.empty() && r.captions.empty()) throw Error("record has no caption: give --text");
      it.caption = text.empty() ? r.captions[0] : text;
      check_prompt(it.caption);
    }
    it.index = opts_.first_index + index;
    it.source = std::move(r);
    pending_.push_back(std::move(it));
  } catch (const std::exception& e) {
    throw Error(fmt::format("{}: {}", what, e.what()));
  }
  if (static_cast<int64_t>(pending_.size()) >= opts_.batch) return flush();
  return {};
}

std::vector<motion::Record> Editor::finish() { return flush(); }

motion::Record Editor::edit(motion::Record record, const std::string& what) {
  if (!pending_.empty()) throw Error("Editor::edit: records are still queued; call finish() first");
  auto out = add(std::move(record), what);
  if (out.empty()) out = flush();
  return std::move(out.at(0));
}

std::vector<motion::Record> Editor::flush() {
  std::vector<motion::Record> result;
  if (pending_.empty()) return result;
  SampleOptions so = opts_.sample;
  so.seed = opts_.seed;
  so.row_seeds.clear();
  for (const auto& it : pending_) so.row_seeds.push_back(record_seed(opts_.seed, it.index));
  std::vector<EditRequest> reqs;
  std::vector<std::string> caps;
  std::vector<torch::Tensor> conds;
  for (const auto& it : pending_) {
    reqs.push_back(it.request);
    caps.push_back(it.caption);
    if (it.condition.defined()) conds.push_back(it.condition);
  }
  auto model = model_.transformer;
  const auto out = edit_tokens(model, text_ && conds.empty() ? text_->encode(caps) : torch::stack(conds), reqs, so);
  std::vector<motion::Array<int32_t>> codes, in_codes;
  for (size_t i = 0; i < pending_.size(); ++i) {
    codes.push_back(to_codes(out[i]));
    if (!pending_[i].features_in) in_codes.push_back(to_codes(pending_[i].request.tokens));
  }
  const bool as_tokens = opts_.output == MotionOutput::kTokens;
  // Decoded one record at a time: batched kernels round differently with the batch size, and
  // the output must not depend on it.
  std::vector<motion::FloatArray> decoded, decoded_in;
  if (!as_tokens) {
    for (const auto& c : codes) decoded.push_back(model_.tokenizer->detokenize(c));
    for (const auto& c : in_codes) decoded_in.push_back(model_.tokenizer->detokenize(c));
  }
  size_t next_in = 0;
  for (size_t i = 0; i < pending_.size(); ++i) {
    const Item& it = pending_[i];
    const int64_t M2 = out[i].size(1);
    // Edited frame ranges: a window that reaches the last token also covers the frames past
    // 4 M that tokenization dropped (features input), unless the length changes.
    std::vector<motion::EditRange> edits;
    for (const auto& w : it.request.windows) {
      int64_t end = kFramesPerToken * w.end;
      if (it.request.allow_length_change) end = kFramesPerToken * M2;
      else if (w.end == it.request.tokens.size(1)) end = it.n_frames;
      edits.push_back({kFramesPerToken * w.begin, end, opts_.parts});
    }
    motion::Record rec;
    if (as_tokens) {
      if (model_.tokenizer) {
        rec = model_.tokenizer->token_record(it.source, codes[i],
                                             it.request.allow_length_change ? kFramesPerToken * M2 : it.n_frames);
      } else {
        rec = record_from_tokens(it.source.name, out[i]);
        rec.fps = it.source.fps;
        rec.captions = it.source.captions;
        const auto meta = rec.meta;
        rec.meta = it.source.meta;
        rec.meta["n_frames"] = meta.at("n_frames");
        if (!model_.tokenizer_hash().empty()) rec.meta["tokenizer"] = model_.tokenizer_hash();
      }
    } else {
      const motion::FloatArray original = it.features_in ? it.original : decoded_in[next_in++];
      motion::FloatArray edited = decoded[i];  // [4 M', 263]
      if (!it.request.allow_length_change && edited.dim(0) < it.n_frames) {
        // Frames past 4 M (never tokenized) inside an edit: hold the last decoded frame.
        motion::FloatArray full({it.n_frames, edited.dim(1)});
        const int64_t D = edited.dim(1);
        std::copy(edited.ptr(), edited.ptr() + edited.numel(), full.ptr());
        for (int64_t t = edited.dim(0); t < it.n_frames; ++t)
          std::copy(edited.ptr() + (edited.dim(0) - 1) * D, edited.ptr() + edited.dim(0) * D, full.ptr() + t * D);
        edited = std::move(full);
      }
      rec = decoded_record(it.source, motion::splice_edit(original, edited, edits, opts_.crossfade), opts_.output);
      rec.meta.erase("tokenizer");
      rec.meta.erase("normalized");
    }
    for (const auto& e : edits) motion::add_record_edit(rec, e);
    rec.meta["editor"] = {{"model", model_.path}, {"seed", opts_.seed}, {"caption", it.caption}};
    result.push_back(std::move(rec));
  }
  pending_.clear();
  return result;
}

}  // namespace bipo
