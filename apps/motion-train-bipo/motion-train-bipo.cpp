// motion-train-bipo: trains the BiPO transformer with the official recipe; every choice of the
// recipe is a flag (BA / PO ablations included). The input is a dataset folder or a stream of
// feature records (tokenized once with --tokenizer, the tokens cached), or token records.
//
// Run folder (--run, default <output>.run/): last.safetensors + last.state (exact resume),
// best.safetensors (lowest validation loss), log.csv, loss.png, the token caches.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "bipo/error.h"
#include "bipo/model.h"
#include "bipo/state_dict.h"
#include "bipo/text_cache.h"
#include "bipo/text_encoder.h"
#include "bipo/token_io.h"
#include "bipo/tokenizer.h"
#include "bipo/transformer.h"
#include "bipo_train/transformer_training.h"
#include "bipo_train/vq_trainer.h"
#include "common/app.h"
#include "common/args.h"
#include "common/progress.h"
#include "common/record_io.h"
#include "motion/io/file.h"
#include "motion/core/record.h"

namespace fs = std::filesystem;

namespace {

struct Item {
  std::string name;
  torch::Tensor tokens;           // [6, L] int64
  std::vector<int64_t> captions;  // indices into the caption list
};

// The cache key of an input: the tokenizer and what the input holds (a dataset folder's split
// list and path, or a file's bytes). Empty for stdin (not cached).
std::string cache_key(const std::string& in, const std::string& split, const std::string& tok_hash) {
  if (in.empty() || in == "-") return "";
  uint64_t h = bipo::fnv1a64(tok_hash.data(), tok_hash.size());
  if (fs::is_directory(in)) {
    const std::string abs = fs::absolute(in).lexically_normal().string();
    h = bipo::fnv1a64(abs.data(), abs.size(), h);
    h = bipo::fnv1a64(split.data(), split.size(), h);
    const fs::path list = fs::path(in) / (split + ".txt");
    if (fs::exists(list)) {
      const std::string f = bipo::file_hash(list.string());
      h = bipo::fnv1a64(f.data(), f.size(), h);
    }
  } else {
    const std::string f = bipo::file_hash(in);
    h = bipo::fnv1a64(f.data(), f.size(), h);
  }
  return fmt::format("{:016x}", h);
}

// Reads token records, or feature records that `tok` turns into tokens (cached as a token
// stream in `cache_dir`). Returns records with kind kTokens. `tok_hash` collects the hash the
// token records carry.
std::vector<motion::Record> read_tokens(const std::string& in, const std::string& split, const bipo::Tokenizer* tok,
                                        const std::string& cache_dir, std::string& tok_hash) {
  const std::string key = tok ? cache_key(in, split, tok->hash()) : "";
  const std::string cache = key.empty() ? "" : (fs::path(cache_dir) / ("tokens-" + key + ".bipo")).string();
  std::vector<motion::Record> recs;
  const bool cached = !cache.empty() && fs::exists(cache);
  if (cached) app::info("using the cached tokens '{}' for '{}' ({})", cache, in, split);
  auto src = app::open_input(cached ? cache : in, split);
  std::vector<motion::Record> features;
  app::for_each_record(*src, [&](motion::Record& r) {
    if (r.kind == motion::RecordKind::kTokens) {
      if (tok) tok->check_token_record(r, "token record");
      const std::string h = r.meta.value("tokenizer", "");
      if (!tok_hash.empty() && !h.empty() && h != tok_hash)
        throw bipo::Error(fmt::format("tokens of tokenizer {} mixed with tokens of tokenizer {}", h, tok_hash));
      if (!h.empty()) tok_hash = h;
      recs.push_back(std::move(r));
    } else if (r.kind == motion::RecordKind::kFeatures) {
      if (!tok) throw bipo::Error("feature records need --tokenizer FILE.tok to be turned into tokens");
      app::require_finite(r.floats(), "features");
      features.push_back(std::move(r));
    } else {
      throw bipo::Error("expected feature or token records, got joints (run motion-features first)");
    }
  });
  if (!features.empty()) {
    app::info("tokenizing {} clips with tokenizer {}", features.size(), tok->hash());
    std::vector<motion::FloatArray> clips;
    for (const auto& r : features) clips.push_back(r.floats());
    const auto toks = tok->tokenize(clips);
    for (size_t i = 0; i < features.size(); ++i) recs.push_back(tok->token_record(features[i], toks[i]));
    tok_hash = tok->hash();
    if (!cache.empty()) {
      fs::create_directories(cache_dir);
      auto sink = app::open_output(cache);
      for (const auto& r : recs) sink->write(r);
      sink->close();
      app::info("cached the tokens in '{}'", cache);
    }
  }
  return recs;
}

}  // namespace

int main(int argc, char** argv) {
  return app::run("motion-train-bipo", [&] {
    auto cli = app::make_cli(
        "motion-train-bipo",
        "Trains the BiPO transformer: pkeep corruption, an AR and a bidirectional pass per step, Partial "
        "Occlusion, the hybrid loss, AdamW (0.5, 0.9) and a multi-step schedule. The input is a dataset folder "
        "or feature records (tokenized once with --tokenizer and cached), or token records from motion-tokenize. "
        "Captions are encoded once and cached. It validates every --eval-every steps and keeps "
        "<run>/last.safetensors, <run>/best.safetensors, log.csv and loss.png; --resume continues exactly. "
        "-o gets the best model (the last one without validation), with the tokenizer recorded.",
        "motion-train-bipo data/synthetic --split train --tokenizer models/tokenizer.tok -o bipo.safetensors "
        "--embed-dim 128 --layers 4 --heads 4 --iters 20000 --batch 64");
    app::CommonOptions o;
    o.split = "train";
    std::string in, encoder = "builtin", cache_dir, csv, tokenizer_path, run_dir, val_in, val_split = "val";
    bipo::TransformerConfig cfg;
    bipo::TransformerTrainOptions t;
    int64_t iters = 300000, batch = 64, save_every = 10000, eval_every = 0, val_items = 256, log_every = 100;
    bool no_ba = false, no_po = false, resume = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o)->required();
    app::add_split(*cli, o);
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--tokenizer", tokenizer_path, "Tokenizer (.tok) for feature inputs; recorded in the model")
        ->check(CLI::ExistingFile);
    cli->add_option("--text-encoder", encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH");
    cli->add_option("--cache-dir", cache_dir, "Folder of the token and caption caches (default: the run folder)");
    cli->add_option("--run", run_dir, "Run folder (default: <output>.run)");
    cli->add_flag("--resume", resume,
                  "Continue exactly from <run>/last.safetensors + last.state with the recorded recipe (--iters may "
                  "raise the total)");
    cli->add_option("--val", val_in, "Validation records (default: the input folder's --val-split)");
    cli->add_option("--val-split", val_split, "Validation split of a dataset-folder input ('' = none)");
    cli->add_option("--val-items", val_items, "Validation clips (the first N)")->check(app::positive());
    cli->add_option("--eval-every", eval_every, "Validate every N iterations (default: --save-every)");
    cli->add_option("--log-every", log_every, "CSV row and progress line every N iterations")->check(app::positive());
    cli->add_option("--csv", csv, "Also write the CSV log here");
    cli->add_option("--embed-dim", cfg.embed_dim, "Width of each part stream")->check(app::positive());
    cli->add_option("--layers", cfg.num_layers, "Transformer layers")->check(app::positive());
    cli->add_option("--heads", cfg.n_head, "Attention heads")->check(app::positive());
    cli->add_option("--dropout", cfg.dropout, "Dropout");
    cli->add_option("--iters", iters, "Training iterations")->check(app::positive());
    cli->add_option("--batch", batch, "Batch size")->check(app::positive());
    cli->add_option("--save-every", save_every, "Checkpoint every N iterations")->check(app::positive());
    cli->add_option("--lr", t.lr, "Learning rate");
    cli->add_option("--milestones", t.milestones, "MultiStepLR milestones")->delimiter(',');
    cli->add_option("--gamma", t.gamma, "MultiStepLR factor");
    cli->add_option("--weight-decay", t.weight_decay, "AdamW weight decay");
    cli->add_option("--lambda", t.lambda, "Weight of the bidirectional loss");
    cli->add_option("--occlusion-prob", t.occlusion_prob, "Partial Occlusion probability (code 0.2, paper 0.4)");
    cli->add_option("--bi-mask-min", t.bi_mask_min, "Least extra masking of the bidirectional pass");
    cli->add_option("--bi-mask-max", t.bi_mask_max, "Most extra masking of the bidirectional pass");
    cli->add_option("--pkeep", t.pkeep, "Input tokens kept (the others become MASK)");
    cli->add_flag("--no-bidirectional", no_ba, "Ablation: no bidirectional pass (no BA)");
    cli->add_flag("--no-occlusion", no_po, "Ablation: no Partial Occlusion (no PO)");
    app::parse(*cli, argc, argv);
    if (o.threads > 0) torch::set_num_threads(o.threads);
    if (eval_every <= 0) eval_every = save_every;
    if (run_dir.empty()) run_dir = o.output + ".run";
    if (cache_dir.empty()) cache_dir = run_dir;
    const std::string last = (fs::path(run_dir) / "last.safetensors").string();
    const std::string state = (fs::path(run_dir) / "last.state").string();
    const std::string best_path = (fs::path(run_dir) / "best.safetensors").string();
    fs::create_directories(run_dir);

    // On resume the recorded recipe wins over the flags: the run continues as it started.
    nlohmann::json recipe;
    std::map<std::string, std::string> resumed_meta;
    if (resume) {
      if (!fs::exists(last) || !fs::exists(state))
        throw bipo::Error(fmt::format("--resume: '{}' or '{}' is missing", last, state));
      resumed_meta = bipo::read_safetensors(last).metadata;
      recipe = nlohmann::json::parse(resumed_meta.at("train"));
      // --iters may extend a finished run; everything else is the recorded recipe.
      if (cli->count("--iters")) recipe["iters"] = iters;
      iters = recipe.at("iters"), batch = recipe.at("batch"), o.seed = recipe.at("seed");
      t.lr = recipe.at("lr"), t.gamma = recipe.at("gamma"), t.weight_decay = recipe.at("weight_decay");
      t.milestones = recipe.at("milestones").get<std::vector<int64_t>>();
      t.lambda = recipe.at("lambda"), t.occlusion_prob = recipe.at("occlusion_prob");
      t.bi_mask_min = recipe.at("bi_mask_min"), t.bi_mask_max = recipe.at("bi_mask_max"), t.pkeep = recipe.at("pkeep");
      no_ba = !recipe.at("bidirectional").get<bool>(), no_po = !recipe.at("occlusion").get<bool>();
      encoder = recipe.at("text_encoder_spec");
    }
    t.bidirectional = !no_ba;
    t.occlusion = !no_po;
    t.seed = o.seed;
    t.validate();

    std::unique_ptr<bipo::Tokenizer> tok;
    if (!tokenizer_path.empty()) tok = std::make_unique<bipo::Tokenizer>(bipo::Tokenizer::load(tokenizer_path));
    std::string tok_hash;
    auto to_items = [&](std::vector<motion::Record>& recs, std::vector<std::string>& texts, int64_t max_tokens) {
      std::vector<Item> items;
      for (auto& r : recs) {
        auto tk = bipo::tokens_from_record(r);
        if (tk.size(1) > max_tokens) tk = tk.narrow(1, 0, max_tokens);
        if (r.captions.empty()) throw bipo::Error(fmt::format("record '{}' has no caption", r.name));
        Item it{r.name, tk, {}};
        for (const auto& c : r.captions) {
          it.captions.push_back(static_cast<int64_t>(texts.size()));
          texts.push_back(c);
        }
        items.push_back(std::move(it));
      }
      return items;
    };
    std::vector<std::string> texts, val_texts;
    auto train_recs = read_tokens(in, o.split, tok.get(), cache_dir, tok_hash);
    if (train_recs.empty()) throw bipo::Error("no training record in the input");
    auto items = to_items(train_recs, texts, cfg.max_tokens());
    train_recs.clear();
    std::vector<Item> val;
    if (val_in.empty() && fs::is_directory(in) && !val_split.empty() && fs::exists(fs::path(in) / (val_split + ".txt")))
      val_in = in;
    if (!val_in.empty()) {
      auto val_recs = read_tokens(val_in, val_in == in ? val_split : "all", tok.get(), cache_dir, tok_hash);
      if (static_cast<int64_t>(val_recs.size()) > val_items) val_recs.resize(val_items);
      val = to_items(val_recs, val_texts, cfg.max_tokens());
    }
    if (resume && resumed_meta.count("tokenizer") && resumed_meta.at("tokenizer") != tok_hash)
      throw bipo::Error(fmt::format("--resume: the run was trained on tokenizer {}, the input has tokenizer {}",
                                    resumed_meta.at("tokenizer"), tok_hash));

    auto enc = bipo::make_text_encoder(encoder);
    cfg.clip_dim = enc->dim();
    const auto feats = bipo::encode_cached(*enc, texts, bipo::text_cache_path(cache_dir, *enc));  // [N, dim]
    torch::Tensor val_feats;
    if (!val.empty()) val_feats = bipo::encode_cached(*enc, val_texts, bipo::text_cache_path(cache_dir, *enc));

    torch::manual_seed(o.seed);
    bipo::BipoTransformer model = resume ? bipo::load_transformer(last) : bipo::BipoTransformer(cfg);
    const int64_t S = model->config().block_size;
    bipo::TransformerTrainer trainer(model, t);
    std::mt19937_64 rng(o.seed);
    double best = 1e30;
    if (resume) {
      std::istringstream extra(trainer.load_state(state));
      extra >> rng >> best;
      if (!extra) throw bipo::Error(fmt::format("'{}': the sampler state is damaged", state));
      app::info("resuming '{}' at iteration {}/{}", run_dir, trainer.iteration(), iters);
    }
    if (!recipe.is_object())
      recipe = {{"iters", iters}, {"batch", batch}, {"seed", o.seed}, {"lr", t.lr}, {"gamma", t.gamma},
                {"weight_decay", t.weight_decay}, {"milestones", t.milestones}, {"lambda", t.lambda},
                {"occlusion_prob", t.occlusion_prob}, {"bi_mask_min", t.bi_mask_min}, {"bi_mask_max", t.bi_mask_max},
                {"pkeep", t.pkeep}, {"bidirectional", t.bidirectional}, {"occlusion", t.occlusion},
                {"text_encoder_spec", encoder}, {"input", in}, {"split", o.split}, {"train_clips", items.size()}};

    // The fixed validation batches: first caption, the whole clip, END then PAD.
    std::vector<bipo::TransformerBatch> val_batches;
    for (size_t b0 = 0; b0 < val.size(); b0 += static_cast<size_t>(batch)) {
      const size_t b1 = std::min(val.size(), b0 + static_cast<size_t>(batch));
      auto targets = torch::full({static_cast<int64_t>(b1 - b0), bipo::kNumParts, S}, bipo::kPadId, torch::kLong);
      std::vector<int64_t> rows;
      for (size_t i = b0; i < b1; ++i) {
        const auto& tk = val[i].tokens;
        targets[i - b0].narrow(1, 0, tk.size(1)).copy_(tk);
        targets[i - b0].select(1, tk.size(1)).fill_(bipo::kEndId);
        rows.push_back(val[i].captions[0]);
      }
      val_batches.push_back({targets, val_feats.index_select(0, torch::tensor(rows, torch::kLong))});
    }
    auto validate = [&] {
      bipo::TransformerStepStats v;
      int64_t n = 0;
      for (size_t i = 0; i < val_batches.size(); ++i) {
        const auto s = trainer.evaluate(val_batches[i], 1000 + i);
        const int64_t k = val_batches[i].targets.size(0);
        v.loss += s.loss * k, v.loss_ar += s.loss_ar * k, v.loss_bi += s.loss_bi * k;
        n += k;
      }
      v.loss /= n, v.loss_ar /= n, v.loss_bi /= n;
      return v;
    };

    auto metadata = [&](const std::string& path, double val_loss) {
      std::map<std::string, std::string> m = {{"iterations", std::to_string(trainer.iteration())},
                                              {"text_encoder", encoder},
                                              {"text_encoder_hash", enc->hash()},
                                              {"train", recipe.dump()}};
      if (!tok_hash.empty()) m["tokenizer"] = tok_hash;
      if (tok) {
        const auto dir = fs::absolute(path).parent_path();
        m["tokenizer_file"] = fs::relative(fs::absolute(tokenizer_path), dir).string();
      }
      if (std::isfinite(val_loss)) m["val_loss"] = fmt::format("{:.6f}", val_loss);
      return m;
    };

    const std::string csv_path = (fs::path(run_dir) / "log.csv").string();
    std::ofstream log(csv_path, resume ? std::ios::app : std::ios::trunc), extra_log;
    const std::string header = "iteration,lr,loss,loss_ar,loss_bi,val_loss,val_ar,val_bi\n";
    if (!resume) log << header;
    if (!csv.empty()) {
      extra_log.open(csv, resume ? std::ios::app : std::ios::trunc);
      if (!resume) extra_log << header;
    }
    std::vector<std::array<double, 4>> curve;
    const bool tty = isatty(STDERR_FILENO) && app::log_level() >= app::LogLevel::kInfo;
    const auto t0 = std::chrono::steady_clock::now();
    const int64_t it0 = trainer.iteration();
    double run_loss = 0;
    int64_t run_n = 0;
    app::info("{} training clips, {} captions, {} validation clips; model {}x{} layers, {} heads; {} iterations",
              items.size(), texts.size(), val.size(), model->config().embed_dim, model->config().num_layers,
              model->config().n_head, iters);
    while (trainer.iteration() < iters) {
      // The official item: random caption; with p = 1/3 drop one token at the head or the tail;
      // END, then PAD to block_size.
      auto targets = torch::full({batch, bipo::kNumParts, S}, bipo::kPadId, torch::kLong);
      std::vector<int64_t> rows;
      for (int64_t b = 0; b < batch; ++b) {
        const auto& item = items[rng() % items.size()];
        rows.push_back(item.captions[rng() % item.captions.size()]);
        auto tk = item.tokens;
        if (tk.size(1) > 1 && rng() % 3 == 0) tk = rng() % 2 ? tk.narrow(1, 0, tk.size(1) - 1) : tk.narrow(1, 1, tk.size(1) - 1);
        targets[b].narrow(1, 0, tk.size(1)).copy_(tk);
        targets[b].select(1, tk.size(1)).fill_(bipo::kEndId);
      }
      const auto s = trainer.step({targets, feats.index_select(0, torch::tensor(rows, torch::kLong))});
      const int64_t it = trainer.iteration();
      run_loss += s.loss, ++run_n;
      const bool eval = it % eval_every == 0 || it == iters;
      const bool save = eval || it % save_every == 0;
      bipo::TransformerStepStats v{NAN, NAN, NAN, 0};
      if (eval && !val_batches.empty()) v = validate();
      if (it % log_every == 0 || eval) {
        const auto row = fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", it, s.lr, s.loss, s.loss_ar,
                                     s.loss_bi, v.loss, v.loss_ar, v.loss_bi);
        log << row << std::flush;  // a live log: tail -f works
        if (extra_log.is_open()) extra_log << row << std::flush;
        curve.push_back({static_cast<double>(it), run_loss / run_n, s.loss_ar, v.loss});
        // The shared bar (common/progress.h); elapsed is scaled so that the rate counts this
        // process's iterations only (after a resume).
        const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        const double elapsed = secs * it / std::max<int64_t>(it - it0, 1);
        const auto line = fmt::format("{}  loss {:.4f} (ar {:.4f} bi {:.4f}) lr {:.2g}",
                                      app::Progress::format_line("training", it, iters, elapsed, "it", 20),
                                      run_loss / run_n, s.loss_ar, s.loss_bi, s.lr);
        if (tty) fmt::print(stderr, "\r{} ", line);
        else app::info("{}", line);
        run_loss = 0, run_n = 0;
      }
      if (eval && !val_batches.empty()) {
        if (tty) fmt::print(stderr, "\n");
        app::info("validation at {}: loss {:.4f} (ar {:.4f}, bi {:.4f}) on {} clips{}", it, v.loss, v.loss_ar, v.loss_bi,
                  val.size(), v.loss < best ? ", the best so far" : "");
        if (v.loss < best) {
          best = v.loss;
          bipo::save_transformer(best_path, model, metadata(best_path, v.loss));
        }
      }
      if (save) {
        log.flush();
        bipo::save_transformer(last, model, metadata(last, v.loss));
        std::ostringstream extra;
        extra << rng << ' ' << fmt::format("{:.17g}", best);
        trainer.save_state(state, extra.str());
        bipo_train::write_loss_plot((fs::path(run_dir) / "loss.png").string(), curve,
                                    {"loss", "AR loss", "val loss (right axis)"});
      }
    }
    if (tty) fmt::print(stderr, "\n");
    // -o: the best model by validation loss, else the last one; the tokenizer path is relative to -o.
    if (fs::exists(best_path) && !val_batches.empty()) {
      auto best_model = bipo::load_transformer(best_path);
      auto m = bipo::read_safetensors(best_path).metadata;
      const auto fresh = metadata(o.output, NAN);  // the tokenizer path relative to -o
      if (fresh.count("tokenizer_file")) m["tokenizer_file"] = fresh.at("tokenizer_file");
      bipo::save_transformer(o.output, best_model, m);
      app::info("wrote '{}' (best validation loss {:.4f}; last: '{}')", o.output, best, last);
    } else {
      bipo::save_transformer(o.output, model, metadata(o.output, NAN));
      app::info("wrote '{}'", o.output);
    }
    return 0;
  });
}
