// motion-edit: regenerate part of a motion with the BiPO transformer (inpaint, outpaint, prefix,
// suffix, frame windows, body parts). Tokens outside the edit stay bit-identical; decoded frames
// outside the edit are the input's, spliced with a short cross-fade at each border.
#include <algorithm>

#include "bipo/edit.h"
#include "bipo/error.h"
#include "bipo/model.h"
#include "bipo/token_io.h"
#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"
#include "motion/core/features.h"
#include "motion/io/npy.h"
#include "motion/core/splice.h"

namespace {
struct Item {
  motion::Record source;
  bool features_in = false;
  motion::FloatArray original;  // features input: [T, 263] as read
  int64_t n_frames = 0;         // frames of the input motion (4 M for tokens)
  bipo::EditRequest request;
  std::string caption;
  torch::Tensor condition;      // [clip_dim] with --condition
};

motion::Array<int32_t> to_codes(const torch::Tensor& t) {  // [6, M] int64 -> int32 array
  const auto c = t.to(torch::kInt).contiguous();
  motion::Array<int32_t> a({c.size(0), c.size(1)});
  std::copy(c.data_ptr<int32_t>(), c.data_ptr<int32_t>() + c.numel(), a.ptr());
  return a;
}
}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-edit", [&] {
    auto cli = app::make_cli(
        "motion-edit",
        "Regenerates part of each motion: the middle 50% (--inpaint), the outer 25% at each end (--outpaint), the "
        "second half (--prefix keeps the first), the first half (--suffix), or frame windows (--frames), optionally "
        "only some body parts (--parts). Input: token records (checked against the model's tokenizer) or feature "
        "records/.npy (tokenized with it; joints are taken as their features). Output (--as): features by default, which motion-render reads (frames "
        "outside the edit are the input's, cross-faded over --crossfade frames inside each border), joints, or "
        "tokens. Known tokens are context on both sides; meta.edits marks the edited frames and parts.",
        "motion-tokenize clip.npy | motion-edit --inpaint --text 'a person jumps' | motion-render -o edit.mp4\n"
        "  motion-edit walk.npy --frames 40:80 --parts L_Arm,R_Arm --text 'a person waves' -o wave.npy\n"
        "  motion-edit walk.bipo --prefix --allow-length-change --as tokens -o longer.bipo");
    app::CommonOptions o;
    std::string in, encoder, clip_vocab, tokenizer_path, as = "features", text, frames, parts_arg, condition;
    bool inpaint = false, outpaint = false, prefix = false, suffix = false, greedy = false, no_refine = false,
         length_change = false;
    int64_t top_k = 0, batch = 32, n_head = 0;
    int crossfade = 4;
    double temperature = 1.0;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_model(*cli, o)->description("BiPO transformer (default: " + bipo::default_model_path() + ")");
    cli->add_option("--tokenizer", tokenizer_path, "Tokenizer of the model (default: the one the model records, "
                    "beside it)")->type_name("FILE")->check(CLI::ExistingFile);
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    auto* g = cli->add_option_group("task", "What to regenerate (exactly one)");
    g->add_flag("--inpaint", inpaint, "The middle 50%");
    g->add_flag("--outpaint", outpaint, "The outer 25% at each end");
    g->add_flag("--prefix", prefix, "Keep the first half, generate the rest");
    g->add_flag("--suffix", suffix, "Keep the last half, generate the beginning");
    g->add_option("--frames", frames, "Frame windows A:B[,C:D] (half-open)")->type_name("A:B[,C:D]");
    g->require_option(1);
    cli->add_option("--parts", parts_arg, "Regenerate only these parts, e.g. L_Arm,R_Arm")->type_name("P[,Q]");
    cli->add_flag("--allow-length-change", length_change, "--prefix: let the model decide where the motion ends");
    cli->add_option("--text", text, "Caption for the edit (default: the record's first caption)");
    cli->add_option("--condition", condition, "Condition vectors (N, clip_dim) .npy instead of text: row i for "
                    "record i, or one row for all")->check(CLI::ExistingFile);
    cli->add_option("--text-encoder", encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH "
                    "(default: the one the model was trained with)");
    cli->add_option("--clip-vocab", clip_vocab, "CLIP BPE vocabulary bpe_simple_vocab_16e6.txt.gz (default: beside "
                    "the clip:PATH weights)")->type_name("FILE")->check(CLI::ExistingFile);
    cli->add_option("--as", as, "Output: features (default), joints or tokens")
        ->check(CLI::IsMember({"tokens", "features", "joints"}));
    cli->add_option("--crossfade", crossfade, "Frames blended inside each border of an edit (features, joints)")
        ->check(CLI::Range(0, 200));
    cli->add_flag("--greedy", greedy, "Argmax decoding instead of sampling");
    cli->add_option("--temperature", temperature, "Softmax temperature")->check(CLI::PositiveNumber);
    cli->add_option("--top-k", top_k, "Sample among the k most likely tokens (0 = off)")->check(CLI::Range(0, 513));
    cli->add_flag("--no-refine", no_refine, "With --allow-length-change: skip the refinement passes");
    cli->add_option("--batch", batch, "Records edited together")->check(app::positive());
    cli->add_option("--n-head", n_head, "Attention heads, for official .pth checkpoints (default 16)");
    app::parse(*cli, argc, argv);
    if (o.threads > 0) torch::set_num_threads(o.threads);
    if (length_change && !prefix) throw bipo::Error("--allow-length-change works with --prefix only");
    if (!text.empty()) bipo::check_prompt(text);
    std::vector<int> parts;
    std::vector<std::string> part_names;
    for (size_t a = 0; !parts_arg.empty() && a <= parts_arg.size();) {
      const auto b = std::min(parts_arg.find(',', a), parts_arg.size());
      part_names.push_back(parts_arg.substr(a, b - a));
      parts.push_back(bipo::part_index(part_names.back()));
      a = b + 1;
    }

    bipo::keep_freed_memory();
    const bipo::Model bm = bipo::load_model(o.model, tokenizer_path, as != "tokens", n_head);
    auto model = bm.transformer;
    torch::Tensor cond_rows;
    if (!condition.empty()) {
      const auto a = motion::read_npy_f32(condition);
      if (a.ndim() != 2 || a.dim(1) != model->config().clip_dim)
        throw bipo::Error(fmt::format("'{}': conditions must be (N, {}), got {}", condition, model->config().clip_dim,
                                      motion::shape_str(a.shape)));
      cond_rows = torch::from_blob(const_cast<float*>(a.ptr()), {a.dim(0), a.dim(1)}, torch::kFloat).clone();
    }
    std::string mismatch;
    auto enc = cond_rows.defined() ? nullptr : bm.make_text_encoder(encoder, clip_vocab, "cpu", &mismatch);
    if (!mismatch.empty()) app::warn("{}", mismatch);
    bipo::SampleOptions so;
    so.greedy = greedy;
    so.temperature = temperature;
    so.top_k = top_k;
    so.refine = !no_refine;
    std::vector<Item> pending;
    auto sink = app::open_output(o.output);
    uint64_t batch_index = 0;

    auto flush = [&] {
      if (pending.empty()) return;
      so.seed = o.seed * 1000003ULL + batch_index++;
      std::vector<bipo::EditRequest> reqs;
      std::vector<std::string> caps;
      std::vector<torch::Tensor> conds;
      for (const auto& it : pending) {
        reqs.push_back(it.request);
        caps.push_back(it.caption);
        if (it.condition.defined()) conds.push_back(it.condition);
      }
      const auto out = bipo::edit_tokens(model, enc ? enc->encode(caps) : torch::stack(conds), reqs, so);
      std::vector<motion::Array<int32_t>> codes, in_codes;
      for (size_t i = 0; i < pending.size(); ++i) {
        codes.push_back(to_codes(out[i]));
        if (!pending[i].features_in) in_codes.push_back(to_codes(pending[i].request.tokens));
      }
      std::vector<motion::FloatArray> decoded, decoded_in;
      if (as != "tokens") {
        decoded = bm.tokenizer->detokenize(codes, static_cast<int>(batch));
        if (!in_codes.empty()) decoded_in = bm.tokenizer->detokenize(in_codes, static_cast<int>(batch));
      }
      size_t next_in = 0;
      for (size_t i = 0; i < pending.size(); ++i) {
        const Item& it = pending[i];
        const int64_t M2 = out[i].size(1);
        // Edited frame ranges: a window that reaches the last token also covers the frames past
        // 4 M that tokenization dropped (features input), unless the length changes.
        std::vector<motion::EditRange> edits;
        for (const auto& w : it.request.windows) {
          int64_t end = 4 * w.end;
          if (it.request.allow_length_change) end = 4 * M2;
          else if (w.end == it.request.tokens.size(1)) end = it.n_frames;
          edits.push_back({4 * w.begin, end, part_names});
        }
        motion::Record rec;
        if (as == "tokens") {
          if (bm.tokenizer) {
            rec = bm.tokenizer->token_record(it.source, codes[i], it.request.allow_length_change ? 4 * M2 : it.n_frames);
          } else {
            rec = bipo::record_from_tokens(it.source.name, out[i]);
            rec.fps = it.source.fps;
            rec.captions = it.source.captions;
            const auto meta = rec.meta;
            rec.meta = it.source.meta;
            rec.meta["n_frames"] = meta.at("n_frames");
            if (!bm.tokenizer_hash().empty()) rec.meta["tokenizer"] = bm.tokenizer_hash();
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
          const auto spliced = motion::splice_edit(original, edited, edits, crossfade);
          rec = as == "joints" ? motion::Record::joints(it.source.name, motion::recover_joints(spliced))
                               : motion::Record::features(it.source.name, spliced);
          rec.fps = it.source.fps;
          rec.captions = it.source.captions;
          rec.meta = it.source.meta;
          rec.meta.erase("n_frames");
          rec.meta.erase("tokenizer");
          rec.meta.erase("normalized");
        }
        for (const auto& e : edits) motion::add_record_edit(rec, e);
        rec.meta["editor"] = {{"model", bm.path}, {"seed", o.seed}, {"caption", it.caption}};
        sink->write(rec);
      }
      pending.clear();
    };

    auto src = app::open_input(in, o.split);
    int64_t index = 0;
    while (auto r = src->next()) {
      const std::string what = r->name.empty() ? fmt::format("{}: record {}", src->what(), index)
                                               : fmt::format("{}: record {} ('{}')", src->what(), index, r->name);
      ++index;
      Item it;
      if (r->kind == motion::RecordKind::kTokens) {
        bm.check_tokens(*r, what);
      } else if (r->kind != motion::RecordKind::kFeatures && r->kind != motion::RecordKind::kJoints) {
        throw bipo::Error(fmt::format("{}: expected token, feature or joint records, got {}", what,
                                      motion::record_kind_name(r->kind)));
      }
      try {
        if (r->kind == motion::RecordKind::kTokens) {
          it.request.tokens = bipo::tokens_from_record(*r);
          it.n_frames = 4 * it.request.tokens.size(1);
        } else {
          if (!bm.tokenizer)
            throw bipo::Error(fmt::format("editing features needs the model's tokenizer: no tokenizer beside '{}' "
                                          "(give --tokenizer FILE.tok)", bm.path));
          if (r->meta.value("normalized", false))
            throw bipo::Error("features are normalized; give unnormalized features (motion-norm --inverse)");
          // Joints are edited as their features (motion-features), which the output then keeps.
          it.original = r->kind == motion::RecordKind::kJoints ? motion::extract_features(r->floats()) : r->floats();
          const int64_t D = bm.tokenizer->normalizer().dim();
          if (it.original.ndim() != 2 || it.original.dim(1) != D || it.original.dim(0) < 4)
            throw bipo::Error(fmt::format("expected features [T >= 4, {}], got {}", D,
                                          motion::shape_str(it.original.shape)));
          const auto codes = bm.tokenizer->tokenize(it.original);  // [6, T / 4]
          it.request.tokens = torch::from_blob(const_cast<int32_t*>(codes.ptr()), {codes.dim(0), codes.dim(1)},
                                               torch::kInt).to(torch::kLong);
          it.features_in = true;
          it.n_frames = it.original.dim(0);
        }
        const int64_t M = it.request.tokens.size(1);
        if (!frames.empty()) {
          for (auto [a, b] : bipo::parse_frame_windows(frames))
            it.request.windows.push_back(bipo::frames_to_tokens(a, b, it.n_frames));
        } else {
          const auto task = inpaint ? bipo::EditTask::kInpaint
                            : outpaint ? bipo::EditTask::kOutpaint
                            : prefix   ? bipo::EditTask::kPrefix
                                       : bipo::EditTask::kSuffix;
          it.request.windows = bipo::task_windows(task, M);
        }
        it.request.parts = parts;
        it.request.allow_length_change = length_change;
        it.request.validate(model->config());
        if (cond_rows.defined()) {
          const int64_t row = cond_rows.size(0) == 1 ? 0 : index - 1;
          if (row >= cond_rows.size(0))
            throw bipo::Error(fmt::format("no condition row {} in '{}' ({} rows)", row, condition, cond_rows.size(0)));
          it.condition = cond_rows[row];
          it.caption = text.empty() && !r->captions.empty() ? r->captions[0] : text;
        } else {
          if (text.empty() && r->captions.empty()) throw bipo::Error("record has no caption: give --text");
          it.caption = text.empty() ? r->captions[0] : text;
          bipo::check_prompt(it.caption);
        }
        it.source = std::move(*r);
        pending.push_back(std::move(it));
        if (static_cast<int64_t>(pending.size()) >= batch) flush();
      } catch (const std::exception& e) {
        throw bipo::Error(fmt::format("{}: {}", what, e.what()));
      }
    }
    flush();
    sink->close();
    return 0;
  });
}
