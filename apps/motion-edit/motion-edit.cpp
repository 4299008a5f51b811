// motion-edit: regenerate part of token records with the BiPO transformer (inpaint, outpaint,
// prefix, suffix, frame windows, body parts). Tokens outside the edit stay bit-identical.
#include "bipo/edit.h"
#include "motion/npy.h"
#include "bipo/text_encoder.h"
#include "bipo/token_io.h"
#include "bipo/transformer.h"
#include "common/app.h"
#include "common/args.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-edit", [&] {
    auto cli = app::make_cli("motion-edit",
                             "Regenerates part of each token record: the middle 50% (--inpaint), the outer 25% at "
                             "each end (--outpaint), the second half (--prefix keeps the first), the first half "
                             "(--suffix), or frame windows (--frames), optionally only some body parts (--parts). "
                             "Known tokens are context on both sides; the output marks the edit in meta.edits.",
                             "motion-edit walk.bipo --model bipo.safetensors --inpaint --text 'a person jumps' -o edit.bipo");
    app::CommonOptions o;
    std::string in, encoder = "builtin", text, frames, parts_arg, condition;
    bool inpaint = false, outpaint = false, prefix = false, suffix = false, greedy = false, no_refine = false,
         length_change = false;
    int64_t top_k = 0, batch = 32, n_head = 0;
    double temperature = 1.0;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_model(*cli, o)->required();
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
    cli->add_option("--text-encoder", encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH");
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
    auto model = bipo::load_transformer(o.model, n_head);
    torch::Tensor cond_rows;
    if (!condition.empty()) {
      const auto a = motion::read_npy_f32(condition);
      if (a.ndim() != 2 || a.dim(1) != model->config().clip_dim)
        throw bipo::Error(fmt::format("'{}': conditions must be (N, {}), got {}", condition, model->config().clip_dim,
                                      motion::shape_str(a.shape)));
      cond_rows = torch::from_blob(const_cast<float*>(a.ptr()), {a.dim(0), a.dim(1)}, torch::kFloat).clone();
    }
    auto enc = cond_rows.defined() ? nullptr : bipo::make_text_encoder(encoder);
    std::vector<torch::Tensor> conds;
    int64_t record_index = 0;
    bipo::SampleOptions so;
    so.greedy = greedy;
    so.temperature = temperature;
    so.top_k = top_k;
    so.refine = !no_refine;
    std::vector<motion::Record> pending;
    std::vector<bipo::EditRequest> reqs;
    std::vector<std::string> caps;
    auto sink = app::open_output(o.output);
    uint64_t batch_index = 0;
    auto flush = [&] {
      if (pending.empty()) return;
      so.seed = o.seed * 1000003ULL + batch_index++;
      const auto out = bipo::edit_tokens(model, enc ? enc->encode(caps) : torch::stack(conds), reqs, so);
      for (size_t i = 0; i < pending.size(); ++i) {
        auto rec = bipo::record_from_tokens(pending[i].name, out[i]);
        rec.captions = pending[i].captions;
        rec.meta = pending[i].meta;
        rec.meta["n_frames"] = 4 * out[i].size(1);
        for (const auto& w : reqs[i].windows) {
          const int64_t end = reqs[i].allow_length_change ? out[i].size(1) : w.end;
          motion::add_record_edit(rec, {4 * w.begin, 4 * end, part_names});
        }
        rec.meta["editor"] = {{"model", o.model}, {"seed", o.seed}, {"caption", caps[i]}};
        sink->write(rec);
      }
      pending.clear();
      reqs.clear();
      caps.clear();
      conds.clear();
    };
    auto src = app::open_input(in, o.split);
    app::for_each_record(*src, [&](motion::Record& r) {
      if (r.kind == motion::RecordKind::kFeatures || r.kind == motion::RecordKind::kJoints)
        throw motion::Error("editing features or joints needs the tokenizer, which this build does not wire yet; "
                            "pipe them through motion-tokenize first");
      bipo::EditRequest q;
      q.tokens = bipo::tokens_from_record(r);
      const int64_t M = q.tokens.size(1);
      if (!frames.empty()) {
        for (auto [a, b] : bipo::parse_frame_windows(frames)) q.windows.push_back(bipo::frames_to_tokens(a, b, 4 * M));
      } else {
        const auto task = inpaint ? bipo::EditTask::kInpaint
                          : outpaint ? bipo::EditTask::kOutpaint
                          : prefix   ? bipo::EditTask::kPrefix
                                     : bipo::EditTask::kSuffix;
        q.windows = bipo::task_windows(task, M);
      }
      q.parts = parts;
      q.allow_length_change = length_change;
      q.validate(model->config());
      if (cond_rows.defined()) {
        const int64_t row = cond_rows.size(0) == 1 ? 0 : record_index;
        if (row >= cond_rows.size(0))
          throw motion::Error(fmt::format("no condition row {} in '{}' ({} rows)", row, condition, cond_rows.size(0)));
        conds.push_back(cond_rows[row]);
        caps.push_back(text.empty() && !r.captions.empty() ? r.captions[0] : text);
      } else {
        if (text.empty() && r.captions.empty()) throw motion::Error("record has no caption: give --text");
        caps.push_back(text.empty() ? r.captions[0] : text);
      }
      ++record_index;
      reqs.push_back(q);
      pending.push_back(r);
      if (static_cast<int64_t>(pending.size()) >= batch) flush();
    });
    flush();
    sink->close();
    return 0;
  });
}
