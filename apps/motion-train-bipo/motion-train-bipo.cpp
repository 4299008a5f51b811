// motion-train-bipo: trains the BiPO transformer with the official recipe; every choice of the
// recipe is a flag (BA / PO ablations included). An adapter over bipo::run_transformer_training
// (bipo_train/transformer_run.h), which documents the run folder.
#include "bipo/generate.h"
#include "bipo_train/blas_threads.h"
#include "bipo_train/transformer_run.h"
#include "common/app.h"
#include "common/args.h"
#include "common/bipo/model_args.h"
#include "common/progress.h"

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
    bipo::TransformerRunOptions r;
    auto& cfg = r.config;
    auto& t = r.train;
    app::DistOptions d;
    bool no_ba = false, no_po = false;
    app::add_input(*cli, r.input);
    app::add_output(*cli, o)->required();
    app::add_split(*cli, o);
    app::add_seed(*cli, o);
    app::add_threads(*cli, o);
    app::add_log_level(*cli);
    cli->add_option("--tokenizer", r.tokenizer, "Tokenizer (.tok) for feature inputs; recorded in the model")
        ->check(CLI::ExistingFile);
    cli->add_option("--text-encoder", r.text_encoder, "Text encoder: builtin, builtin:PATH, clip:PATH, clip-state:PATH");
    cli->add_option("--cache-dir", r.cache_dir, "Folder of the token and caption caches (default: the run folder)");
    cli->add_option("--run", r.run_dir, "Run folder (default: <output>.run)");
    cli->add_flag("--resume", r.resume,
                  "Continue exactly from <run>/last.safetensors + last.state with the recorded recipe (--iters may "
                  "raise the total)");
    cli->add_option("--val", r.val_input, "Validation records (default: the input folder's --val-split)");
    cli->add_option("--val-split", r.val_split, "Validation split of a dataset-folder input ('' = none)");
    cli->add_option("--val-items", r.val_items, "Validation clips (the first N)")->check(app::positive());
    cli->add_option("--eval-every", r.eval_every, "Validate every N iterations (default: --save-every)");
    cli->add_option("--log-every", r.log_every, "CSV row and progress line every N iterations")->check(app::positive());
    cli->add_option("--csv", r.csv, "Also write the CSV log here");
    cli->add_option("--embed-dim", cfg.embed_dim, "Width of each part stream")->check(app::positive());
    cli->add_option("--layers", cfg.num_layers, "Transformer layers")->check(app::positive());
    cli->add_option("--heads", cfg.n_head, "Attention heads")->check(app::positive());
    cli->add_option("--dropout", cfg.dropout, "Dropout");
    cli->add_option("--iters", r.iters, "Training iterations")->check(app::positive());
    cli->add_option("--batch", r.batch, "Global batch size: with N ranks each trains on its 1/N of every batch, "
                    "so that the run is the same training as one process")->check(app::positive());
    cli->add_option("--micro-batch", t.micro_batch,
                    "Run each (rank's) batch as chunks of at most N rows with gradient accumulation, one update "
                    "per batch: the same training up to float summation order and dropout draws, in less memory "
                    "(0 = the whole batch at once)")->check(CLI::NonNegativeNumber);
    cli->add_option("--save-every", r.save_every, "Checkpoint every N iterations")->check(app::positive());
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
    app::add_dist_options(*cli, d);
    app::parse(*cli, argc, argv);
    app::apply_threads(o);
    // Every step allocates and frees the same activations: keep them in the heap instead of
    // faulting fresh pages in each time (as the generation tools do).
    bipo::keep_freed_memory();
    bipo_train::pin_blas_threads(torch::get_num_threads());  // docs/apps.md "Determinism"
    r.output = o.output;
    r.split = o.split;
    r.seed = o.seed;
    r.iters_given = cli->count("--iters") > 0;
    t.bidirectional = !no_ba;
    t.occlusion = !no_po;

    app::StatusLine status;
    r.log = [&](const std::string& msg) { status.message(msg); };
    r.progress = [&](const bipo::TransformerRunProgress& p) {
      status.draw(fmt::format("{}  loss {:.4f} (ar {:.4f} bi {:.4f}) lr {:.2g}",
                              app::Progress::format_line("training", p.iteration, p.iters, p.elapsed_s, "it", 20),
                              p.loss, p.loss_ar, p.loss_bi, p.lr));
    };
    r.dist = app::join_dist(d);
    bipo::run_transformer_training(r);
    return 0;
  });
}
