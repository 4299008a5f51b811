// motion-train-bipo: trains the BiPO transformer on token records (from motion-tokenize) with
// the official recipe; every choice of the recipe is a flag (BA / PO ablations included).
#include <fstream>
#include <random>

#include "bipo/text_cache.h"
#include "bipo/text_encoder.h"
#include "bipo/token_io.h"
#include "bipo/transformer.h"
#include "bipo_train/transformer_training.h"
#include "common/app.h"
#include "common/args.h"
#include "common/progress.h"
#include "common/record_io.h"

int main(int argc, char** argv) {
  return app::run("motion-train-bipo", [&] {
    auto cli = app::make_cli("motion-train-bipo",
                             "Trains the BiPO transformer on captioned token records: pkeep corruption, an AR and a "
                             "bidirectional pass per step, Partial Occlusion, the hybrid loss, AdamW (0.5, 0.9) and "
                             "a multi-step schedule. Captions are encoded once and cached.",
                             "motion-tokenize dataset/ --split train | motion-train-bipo -o bipo.safetensors --iters 1000");
    app::CommonOptions o;
    std::string in, encoder = "builtin", cache_dir = ".", csv;
    bipo::TransformerConfig cfg;
    bipo::TransformerTrainOptions t;
    int64_t iters = 300000, batch = 64, save_every = 10000;
    bool no_ba = false, no_po = false;
    app::add_input(*cli, in);
    app::add_output(*cli, o)->required();
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--text-encoder", encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH");
    cli->add_option("--cache-dir", cache_dir, "Folder of the caption-embedding cache");
    cli->add_option("--csv", csv, "Write iteration, lr and losses here every --log-every steps");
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
    t.bidirectional = !no_ba;
    t.occlusion = !no_po;
    t.seed = o.seed;
    t.validate();

    struct Item {
      torch::Tensor tokens;  // [6, L]
      std::vector<int64_t> captions;  // indices into texts
    };
    std::vector<Item> items;
    std::vector<std::string> texts;
    auto src = app::open_input(in, o.split);
    app::for_each_record(*src, [&](motion::Record& r) {
      auto tok = bipo::tokens_from_record(r);
      if (tok.size(1) > cfg.max_tokens()) tok = tok.narrow(1, 0, cfg.max_tokens());
      if (r.captions.empty()) throw motion::Error("record has no caption");
      Item it{tok, {}};
      for (const auto& c : r.captions) {
        it.captions.push_back(static_cast<int64_t>(texts.size()));
        texts.push_back(c);
      }
      items.push_back(std::move(it));
    });
    if (items.empty()) throw bipo::Error("no training record in the input");
    auto enc = bipo::make_text_encoder(encoder);
    cfg.clip_dim = enc->dim();
    const auto feats = bipo::encode_cached(*enc, texts, bipo::text_cache_path(cache_dir, *enc));  // [N, dim]

    torch::manual_seed(o.seed);
    bipo::BipoTransformer model(cfg);
    bipo::TransformerTrainer trainer(model, t);
    std::mt19937_64 rng(o.seed);
    std::ofstream log;
    if (!csv.empty()) {
      log.open(csv);
      log << "iteration,lr,loss,loss_ar,loss_bi\n";
    }
    app::Progress bar("training", iters, "iters");
    const int64_t S = cfg.block_size;
    for (int64_t it = 0; it < iters; ++it) {
      // The official item: random caption; with p = 1/3 drop one token at the head or the tail;
      // END, then PAD to block_size.
      auto targets = torch::full({batch, bipo::kNumParts, S}, bipo::kPadId, torch::kLong);
      std::vector<int64_t> rows;
      for (int64_t b = 0; b < batch; ++b) {
        const auto& item = items[rng() % items.size()];
        rows.push_back(item.captions[rng() % item.captions.size()]);
        auto tok = item.tokens;
        if (tok.size(1) > 1 && rng() % 3 == 0) tok = rng() % 2 ? tok.narrow(1, 0, tok.size(1) - 1) : tok.narrow(1, 1, tok.size(1) - 1);
        targets[b].narrow(1, 0, tok.size(1)).copy_(tok);
        targets[b].select(1, tok.size(1)).fill_(bipo::kEndId);
      }
      const auto s = trainer.step({targets, feats.index_select(0, torch::tensor(rows, torch::kLong))});
      bar.tick();
      if (log.is_open()) log << it + 1 << ',' << s.lr << ',' << s.loss << ',' << s.loss_ar << ',' << s.loss_bi << '\n';
      if ((it + 1) % save_every == 0 || it + 1 == iters)
        bipo::save_transformer(o.output, model, {{"iterations", std::to_string(it + 1)}, {"text_encoder", enc->name()},
                                                 {"text_encoder_hash", enc->hash()}});
    }
    bar.finish();
    return 0;
  });
}
