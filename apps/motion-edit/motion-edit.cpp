// motion-edit: regenerate part of a motion with the BiPO transformer (inpaint, outpaint, prefix,
// suffix, frame windows, body parts). An adapter over bipo::Editor (bipo/editor.h).
#include <algorithm>

#include "bipo/editor.h"
#include "bipo/error.h"
#include "bipo/token_io.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/record_io.h"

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
    app::ModelOptions m;
    bipo::EditorOptions eo;
    std::string in, frames, parts, condition, shard;
    bool inpaint = false, outpaint = false, prefix = false, suffix = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o);
    app::add_model_options(*cli, o, m);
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
    cli->add_option("--parts", parts, "Regenerate only these parts, e.g. L_Arm,R_Arm")->type_name("P[,Q]");
    cli->add_flag("--allow-length-change", eo.allow_length_change, "--prefix: let the model decide where the motion ends");
    cli->add_option("--text", eo.text, "Caption for the edit (default: the record's first caption)");
    cli->add_option("--condition", condition, "Condition vectors (N, clip_dim) .npy instead of text: row i for "
                    "record i, or one row for all")->check(CLI::ExistingFile);
    app::add_output_kind(*cli, m, "Output: features (default), joints or tokens");
    cli->add_option("--crossfade", eo.crossfade, "Frames blended inside each border of an edit (features, joints)")
        ->check(CLI::Range(0, 200));
    app::add_sample_options(*cli, eo.sample, "With --allow-length-change: skip the refinement passes");
    cli->add_option("--batch", eo.batch, "Records edited together (the output does not depend on it)")
        ->check(app::positive());
    app::add_shard(*cli, shard);
    app::parse(*cli, argc, argv);
    app::apply_threads(o);
    if (!frames.empty()) eo.frames = bipo::parse_frame_windows(frames);
    else eo.task = inpaint ? bipo::EditTask::kInpaint : outpaint ? bipo::EditTask::kOutpaint
                 : prefix  ? bipo::EditTask::kPrefix  : bipo::EditTask::kSuffix;
    for (size_t a = 0; !parts.empty() && a <= parts.size();) {
      const auto b = std::min(parts.find(',', a), parts.size());
      eo.parts.push_back(parts.substr(a, b - a));
      a = b + 1;
    }
    eo.seed = o.seed;
    eo.output = bipo::parse_motion_output(m.output);
    eo.validate();

    const bipo::Model model = app::load_model(o, m);
    if (!condition.empty()) {
      eo.conditions = bipo::read_condition_rows(condition, model.transformer->config().clip_dim);
      eo.conditions_name = condition;
    }
    app::ShardedInput src(in, o.split, app::resolve_shard(shard));
    eo.first_index = src.begin();  // condition rows and seeds follow the record's place in the input
    bipo::Editor editor(model, condition.empty() ? app::make_text_encoder(model, m) : nullptr, eo);
    auto sink = app::open_output(o.output);
    while (auto r = src.next())
      for (const auto& rec : editor.add(std::move(*r), src.where(*r))) sink->write(rec);
    for (const auto& rec : editor.finish()) sink->write(rec);
    sink->close();
    return 0;
  });
}
