#include "bipo_train/transformer_run.h"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo/text_cache.h"
#include "bipo/text_encoder.h"
#include "bipo/token_io.h"
#include "bipo/tokenizer.h"
#include "bipo_train/checkpoint.h"
#include "bipo_train/vq_trainer.h"
#include "motion/stream/record_source.h"

namespace fs = std::filesystem;

namespace bipo {
namespace {

struct Item {
  std::string name;
  torch::Tensor tokens;           // [6, L] int64
  std::vector<int64_t> captions;  // indices into the caption list
};

void say(const TransformerRunOptions& o, const std::string& msg) {
  if (o.log) o.log(msg);
}

void require_finite(const motion::FloatArray& a) {
  const int64_t row = a.ndim() > 1 ? a.numel() / std::max<int64_t>(1, a.dim(0)) : 1;
  for (int64_t i = 0; i < a.numel(); ++i)
    if (!std::isfinite(a.data[i]))
      throw Error(fmt::format("features: expected finite values, got {} at frame {}, column {}", a.data[i], i / row,
                              i % row));
}

// The cache key of an input: the tokenizer and what the input holds (a dataset folder's split
// list and path, or a file's bytes). Empty for stdin (not cached).
std::string cache_key(const std::string& in, const std::string& split, const std::string& tok_hash) {
  if (in.empty() || in == "-") return "";
  uint64_t h = fnv1a64(tok_hash.data(), tok_hash.size());
  if (fs::is_directory(in)) {
    const std::string abs = fs::absolute(in).lexically_normal().string();
    h = fnv1a64(abs.data(), abs.size(), h);
    h = fnv1a64(split.data(), split.size(), h);
    const fs::path list = fs::path(in) / (split + ".txt");
    if (fs::exists(list)) {
      const std::string f = file_hash(list.string());
      h = fnv1a64(f.data(), f.size(), h);
    }
  } else {
    const std::string f = file_hash(in);
    h = fnv1a64(f.data(), f.size(), h);
  }
  return fmt::format("{:016x}", h);
}

// Reads token records, or feature records that `tok` turns into tokens (cached as a token
// stream in `cache_dir`). Returns records with kind kTokens. `tok_hash` collects the hash the
// token records carry.
std::vector<motion::Record> read_tokens(const TransformerRunOptions& o, const std::string& in,
                                        const std::string& split, const Tokenizer* tok, std::string& tok_hash,
                                        bool write_cache = true) {
  const std::string key = tok ? cache_key(in, split, tok->hash()) : "";
  const std::string cache = key.empty() ? "" : (fs::path(o.cache_dir) / ("tokens-" + key + ".bipo")).string();
  std::vector<motion::Record> recs;
  const bool cached = !cache.empty() && fs::exists(cache);
  if (cached) say(o, fmt::format("using the cached tokens '{}' for '{}' ({})", cache, in, split));
  motion::RecordSource src(cached ? cache : in, split);
  std::vector<motion::Record> features;
  for (int64_t index = 0; auto r = src.next(); ++index) {
    try {
      if (r->kind == motion::RecordKind::kTokens) {
        if (tok) tok->check_token_record(*r, "token record");
        const std::string h = r->meta.value("tokenizer", "");
        if (!tok_hash.empty() && !h.empty() && h != tok_hash)
          throw Error(fmt::format("tokens of tokenizer {} mixed with tokens of tokenizer {}", h, tok_hash));
        if (!h.empty()) tok_hash = h;
        recs.push_back(std::move(*r));
      } else if (r->kind == motion::RecordKind::kFeatures) {
        if (!tok) throw Error("feature records need --tokenizer FILE.tok to be turned into tokens");
        require_finite(r->floats());
        features.push_back(std::move(*r));
      } else {
        throw Error("expected feature or token records, got joints (run motion-features first)");
      }
    } catch (const std::exception& e) {
      const std::string where = r->name.empty() ? fmt::format("{}: record {}", src.what(), index)
                                                : fmt::format("{}: record {} ('{}')", src.what(), index, r->name);
      throw Error(fmt::format("{}: {}", where, e.what()));
    }
  }
  if (!features.empty()) {
    say(o, fmt::format("tokenizing {} clips with tokenizer {}", features.size(), tok->hash()));
    std::vector<motion::FloatArray> clips;
    for (const auto& r : features) clips.push_back(r.floats());
    const auto toks = tok->tokenize(clips);
    for (size_t i = 0; i < features.size(); ++i) recs.push_back(tok->token_record(features[i], toks[i]));
    tok_hash = tok->hash();
    if (!cache.empty() && write_cache) {
      fs::create_directories(o.cache_dir);
      motion::RecordSink sink(cache);
      for (const auto& r : recs) sink.write(r);
      sink.close();
      say(o, fmt::format("cached the tokens in '{}'", cache));
    }
  }
  return recs;
}

std::vector<Item> to_items(std::vector<motion::Record>& recs, std::vector<std::string>& texts, int64_t max_tokens) {
  std::vector<Item> items;
  for (auto& r : recs) {
    auto tk = tokens_from_record(r);
    if (tk.size(1) > max_tokens) tk = tk.narrow(1, 0, max_tokens);
    if (r.captions.empty()) throw Error(fmt::format("record '{}' has no caption", r.name));
    Item it{r.name, tk, {}};
    for (const auto& c : r.captions) {
      it.captions.push_back(static_cast<int64_t>(texts.size()));
      texts.push_back(c);
    }
    items.push_back(std::move(it));
  }
  return items;
}

// A target row: per part the codes, END, then PAD to the block.
void fill_target(torch::Tensor row, const torch::Tensor& tk) {
  row.narrow(1, 0, tk.size(1)).copy_(tk);
  row.select(1, tk.size(1)).fill_(kEndId);
}

uint64_t data_hash(const std::vector<Item>& items, const std::vector<std::string>& texts) {
  uint64_t h = fnv1a64("", 0);
  for (const auto& it : items) {
    const auto t = it.tokens.contiguous();
    h = fnv1a64(t.data_ptr(), t.nbytes(), h);
    for (auto c : it.captions) h = fnv1a64(texts[c].data(), texts[c].size(), h);
  }
  return h;
}

}  // namespace

void TransformerRunOptions::validate() const {
  if (output.empty()) throw Error("train: no output file");
  if (dist && batch < dist->world_size())
    throw Error(fmt::format("train: the global batch {} is smaller than the {} ranks", batch, dist->world_size()));
  if (iters < 1 || batch < 1 || save_every < 1 || log_every < 1 || val_items < 1)
    throw Error(fmt::format("train: iters ({}), batch ({}), save_every ({}), log_every ({}) and val_items ({}) "
                            "must be >= 1", iters, batch, save_every, log_every, val_items));
  train.validate();
}

TransformerRunResult run_transformer_training(TransformerRunOptions o) {
  if (o.eval_every <= 0) o.eval_every = o.save_every;
  if (o.run_dir.empty()) o.run_dir = o.output + ".run";
  if (o.cache_dir.empty()) o.cache_dir = o.run_dir;
  const std::string last = (fs::path(o.run_dir) / "last.safetensors").string();
  const std::string state = (fs::path(o.run_dir) / "last.state").string();
  const std::string best_path = (fs::path(o.run_dir) / "best.safetensors").string();
  const std::string prev = (fs::path(o.run_dir) / "last.prev.safetensors").string();  // bipo_train/checkpoint.h
  auto& t = o.train;
  DistGroup* dist = o.dist.get();
  const bool lead = !dist || dist->rank() == 0;  // rank 0 validates and writes
  if (!lead) o.log = nullptr, o.progress = nullptr;
  if (lead) fs::create_directories(o.run_dir);
  fs::create_directories(o.cache_dir);

  // On resume the recorded recipe wins over the options: the run continues as it started.
  nlohmann::json recipe;
  std::map<std::string, std::string> resumed_meta;
  if (o.resume) {
    if (!fs::exists(last) || !fs::exists(state))
      throw Error(fmt::format("--resume: '{}' or '{}' is missing", last, state));
    if (lead && bipo_train::match_checkpoint_to_state(last, prev, state, [](const std::string& p) -> int64_t {
          try {
            return std::stoll(read_safetensors(p).metadata.at("iterations"));
          } catch (const std::exception& e) {
            throw Error(fmt::format("--resume: '{}': no training iteration recorded: {}", p, e.what()));
          }
        }))
      say(o, fmt::format("the run stopped between its two checkpoint files: resuming from '{}'", prev));
    resumed_meta = read_safetensors(last).metadata;
    recipe = nlohmann::json::parse(resumed_meta.at("train"));
    // iters may extend a finished run; everything else is the recorded recipe.
    if (o.iters_given) recipe["iters"] = o.iters;
    o.iters = recipe.at("iters"), o.batch = recipe.at("batch"), o.seed = recipe.at("seed");
    t.lr = recipe.at("lr"), t.gamma = recipe.at("gamma"), t.weight_decay = recipe.at("weight_decay");
    t.milestones = recipe.at("milestones").get<std::vector<int64_t>>();
    t.lambda = recipe.at("lambda"), t.occlusion_prob = recipe.at("occlusion_prob");
    t.bi_mask_min = recipe.at("bi_mask_min"), t.bi_mask_max = recipe.at("bi_mask_max"), t.pkeep = recipe.at("pkeep");
    t.bidirectional = recipe.at("bidirectional").get<bool>(), t.occlusion = recipe.at("occlusion").get<bool>();
    o.text_encoder = recipe.at("text_encoder_spec");
  }
  t.seed = o.seed;
  o.validate();

  std::unique_ptr<Tokenizer> tok;
  if (!o.tokenizer.empty()) tok = std::make_unique<Tokenizer>(Tokenizer::load(o.tokenizer));
  std::string tok_hash;
  std::vector<std::string> texts, val_texts;
  // Rank 0 reads (and caches) first; the others then find the caches it wrote.
  if (dist && !lead) dist->barrier("waiting for rank 0 to read the data");
  auto train_recs = read_tokens(o, o.input, o.split, tok.get(), tok_hash, lead);
  if (train_recs.empty()) throw Error("no training record in the input");
  auto items = to_items(train_recs, texts, o.config.max_tokens());
  train_recs.clear();
  std::vector<Item> val;
  std::string val_in = o.val_input;
  if (val_in.empty() && fs::is_directory(o.input) && !o.val_split.empty() &&
      fs::exists(fs::path(o.input) / (o.val_split + ".txt")))
    val_in = o.input;
  if (!val_in.empty()) {
    auto val_recs = read_tokens(o, val_in, val_in == o.input ? o.val_split : "all", tok.get(), tok_hash, lead);
    if (static_cast<int64_t>(val_recs.size()) > o.val_items) val_recs.resize(o.val_items);
    val = to_items(val_recs, val_texts, o.config.max_tokens());
  }
  if (o.resume && resumed_meta.count("tokenizer") && resumed_meta.at("tokenizer") != tok_hash)
    throw Error(fmt::format("--resume: the run was trained on tokenizer {}, the input has tokenizer {}",
                            resumed_meta.at("tokenizer"), tok_hash));

  auto enc = make_text_encoder(o.text_encoder);
  o.config.clip_dim = enc->dim();
  const auto feats = encode_cached(*enc, texts, text_cache_path(o.cache_dir, *enc));  // [N, dim]
  torch::Tensor val_feats;
  if (!val.empty()) val_feats = encode_cached(*enc, val_texts, text_cache_path(o.cache_dir, *enc));
  if (dist && lead) dist->barrier("waiting for rank 0 to read the data");

  torch::manual_seed(o.seed);
  BipoTransformer model = o.resume ? load_transformer(last) : BipoTransformer(o.config);
  const int64_t S = model->config().block_size;
  TransformerTrainer trainer(model, t);
  if (dist) trainer.set_dist(o.dist, o.batch);  // every replica starts from rank 0's weights
  std::mt19937_64 rng(o.seed);
  double best = 1e30;
  if (o.resume) {
    std::istringstream extra(trainer.load_state(state));
    extra >> rng >> best;
    if (!extra) throw Error(fmt::format("'{}': the sampler state is damaged", state));
    say(o, fmt::format("resuming '{}' at iteration {}/{}", o.run_dir, trainer.iteration(), o.iters));
    const int recorded = std::stoi(resumed_meta.count("world_size") ? resumed_meta.at("world_size") : "1");
    const int now = dist ? dist->world_size() : 1;
    if (recorded != now)
      say(o, fmt::format("warning: the run was trained on {} rank(s) and continues on {}: the batches and draws are "
                         "the same, only dropout draws differ", recorded, now));
  }
  // Dropout is the only per-rank stream (torch's default generator; rank 0 keeps the usual one).
  if (dist && !lead) torch::manual_seed(o.seed + 1000003ULL * dist->rank() + trainer.iteration());
  if (!recipe.is_object())
    recipe = {{"iters", o.iters}, {"batch", o.batch}, {"seed", o.seed}, {"lr", t.lr}, {"gamma", t.gamma},
              {"weight_decay", t.weight_decay}, {"milestones", t.milestones}, {"lambda", t.lambda},
              {"occlusion_prob", t.occlusion_prob}, {"bi_mask_min", t.bi_mask_min}, {"bi_mask_max", t.bi_mask_max},
              {"pkeep", t.pkeep}, {"bidirectional", t.bidirectional}, {"occlusion", t.occlusion},
              {"text_encoder_spec", o.text_encoder}, {"input", o.input}, {"split", o.split},
              {"train_clips", items.size()}};
  if (dist) {
    auto fp = recipe;
    fp.erase("input");
    fp["model"] = {{"embed_dim", model->config().embed_dim}, {"num_layers", model->config().num_layers},
                   {"n_head", model->config().n_head}, {"dropout", model->config().dropout},
                   {"clip_dim", model->config().clip_dim}, {"block_size", model->config().block_size}};
    fp["data"] = fmt::format("{:016x}", data_hash(items, texts));
    fp["val_clips"] = val.size();
    fp["tokenizer"] = tok_hash;
    fp["text_encoder_hash"] = enc->hash();
    fp["iteration"] = trainer.iteration();
    check_same_config(*dist, fp.dump());
  }

  // The fixed validation batches: first caption, the whole clip, END then PAD.
  std::vector<TransformerBatch> val_batches;
  for (size_t b0 = 0; b0 < val.size(); b0 += static_cast<size_t>(o.batch)) {
    const size_t b1 = std::min(val.size(), b0 + static_cast<size_t>(o.batch));
    auto targets = torch::full({static_cast<int64_t>(b1 - b0), kNumParts, S}, kPadId, torch::kLong);
    std::vector<int64_t> rows;
    for (size_t i = b0; i < b1; ++i) {
      fill_target(targets[i - b0], val[i].tokens);
      rows.push_back(val[i].captions[0]);
    }
    val_batches.push_back({targets, val_feats.index_select(0, torch::tensor(rows, torch::kLong))});
  }
  auto validate = [&] {
    TransformerStepStats v;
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
                                            {"text_encoder", o.text_encoder},
                                            {"text_encoder_hash", enc->hash()},
                                            {"train", recipe.dump()}};
    if (!tok_hash.empty()) m["tokenizer"] = tok_hash;
    if (tok) {
      const auto dir = fs::absolute(path).parent_path();
      m["tokenizer_file"] = fs::relative(fs::absolute(o.tokenizer), dir).string();
    }
    if (std::isfinite(val_loss)) m["val_loss"] = fmt::format("{:.6f}", val_loss);
    m["world_size"] = std::to_string(dist ? dist->world_size() : 1);
    return m;
  };

  const std::string csv_path = (fs::path(o.run_dir) / "log.csv").string();
  std::ofstream log, extra_log;
  if (lead && o.resume) {
    bipo_train::trim_log(csv_path, trainer.iteration());
    if (!o.csv.empty()) bipo_train::trim_log(o.csv, trainer.iteration());
  }
  if (lead) log.open(csv_path, o.resume ? std::ios::app : std::ios::trunc);
  const std::string header = "iteration,lr,loss,loss_ar,loss_bi,val_loss,val_ar,val_bi\n";
  if (lead && !o.resume) log << header;
  if (lead && !o.csv.empty()) {
    extra_log.open(o.csv, o.resume ? std::ios::app : std::ios::trunc);
    if (!o.resume) extra_log << header;
  }
  std::vector<std::array<double, 4>> curve;
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t it0 = trainer.iteration();
  double run_loss = 0;
  int64_t run_n = 0;
  say(o, fmt::format("{} training clips, {} captions, {} validation clips; model {}x{} layers, {} heads; {} iterations",
                     items.size(), texts.size(), val.size(), model->config().embed_dim, model->config().num_layers,
                     model->config().n_head, o.iters));
  while (trainer.iteration() < o.iters) {
    // The official item: random caption; with p = 1/3 drop one token at the head or the tail;
    // END, then PAD to block_size.
    auto targets = torch::full({o.batch, kNumParts, S}, kPadId, torch::kLong);
    std::vector<int64_t> rows;
    for (int64_t b = 0; b < o.batch; ++b) {
      const auto& item = items[rng() % items.size()];
      rows.push_back(item.captions[rng() % item.captions.size()]);
      auto tk = item.tokens;
      if (tk.size(1) > 1 && rng() % 3 == 0)
        tk = rng() % 2 ? tk.narrow(1, 0, tk.size(1) - 1) : tk.narrow(1, 1, tk.size(1) - 1);
      fill_target(targets[b], tk);
    }
    auto clip = feats.index_select(0, torch::tensor(rows, torch::kLong));
    int64_t first = 0;
    if (dist) {
      // This rank's rows of the global batch.
      const auto [b0, b1] = rank_slice(o.batch, dist->rank(), dist->world_size());
      targets = targets.narrow(0, b0, b1 - b0), clip = clip.narrow(0, b0, b1 - b0), first = b0;
      dist->heartbeat(trainer.iteration());
    }
    const auto s = trainer.step({targets, clip, first});
    const int64_t it = trainer.iteration();
    run_loss += s.loss, ++run_n;
    const bool eval = it % o.eval_every == 0 || it == o.iters;
    const bool save = eval || it % o.save_every == 0;
    TransformerStepStats v{NAN, NAN, NAN, 0};
    if (!lead) continue;
    if (eval && !val_batches.empty()) v = validate();
    if (it % o.log_every == 0 || eval) {
      const auto row = fmt::format("{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", it, s.lr, s.loss,
                                   s.loss_ar, s.loss_bi, v.loss, v.loss_ar, v.loss_bi);
      log << row << std::flush;  // a live log: tail -f works
      if (extra_log.is_open()) extra_log << row << std::flush;
      curve.push_back({static_cast<double>(it), run_loss / run_n, s.loss_ar, v.loss});
      if (o.progress) {
        // elapsed is scaled so that the rate counts this process's iterations only (after a resume).
        const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        TransformerRunProgress p{it, o.iters, secs * it / std::max<int64_t>(it - it0, 1), run_loss / run_n,
                                 s.loss_ar, s.loss_bi, s.lr};
        o.progress(p);
      }
      run_loss = 0, run_n = 0;
    }
    if (eval && !val_batches.empty()) {
      say(o, fmt::format("validation at {}: loss {:.4f} (ar {:.4f}, bi {:.4f}) on {} clips{}", it, v.loss, v.loss_ar,
                         v.loss_bi, val.size(), v.loss < best ? ", the best so far" : ""));
      if (v.loss < best) {
        best = v.loss;
        save_transformer(best_path, model, metadata(best_path, v.loss));
      }
    }
    if (save) {
      log.flush();
      bipo_train::keep_previous_checkpoint(last, prev);
      save_transformer(last, model, metadata(last, v.loss));
      std::ostringstream extra;
      extra << rng << ' ' << fmt::format("{:.17g}", best);
      trainer.save_state(state, extra.str());
      bipo_train::write_loss_plot((fs::path(o.run_dir) / "loss.png").string(), curve,
                                  {"loss", "AR loss", "val loss (right axis)"});
    }
  }
  TransformerRunResult result{trainer.iteration(), val_batches.empty() ? INFINITY : best, o.output};
  if (!lead) {
    dist->barrier("waiting for rank 0 to write the model");
    return result;
  }
  // output: the best model by validation loss, else the last one; the tokenizer path is relative to it.
  if (fs::exists(best_path) && !val_batches.empty()) {
    auto best_model = load_transformer(best_path);
    auto m = read_safetensors(best_path).metadata;
    const auto fresh = metadata(o.output, NAN);
    if (fresh.count("tokenizer_file")) m["tokenizer_file"] = fresh.at("tokenizer_file");
    save_transformer(o.output, best_model, m);
    say(o, fmt::format("wrote '{}' (best validation loss {:.4f}; last: '{}')", o.output, best, last));
  } else {
    save_transformer(o.output, model, metadata(o.output, NAN));
    say(o, fmt::format("wrote '{}'", o.output));
  }
  if (dist) dist->barrier("the end of training");
  return result;
}

}  // namespace bipo
