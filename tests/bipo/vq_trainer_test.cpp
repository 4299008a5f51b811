#include "bipo_train/vq_trainer.h"

#include <filesystem>

#include <catch2/catch.hpp>
#include <random>

#include "bipo/convert.h"
#include "bipo/error.h"
#include "bipo/state_dict.h"
#include "bipo_train/vq_run.h"
#include "motion/core/features.h"
#include "motion/io/npy.h"
#include "test_data.h"

using namespace bipo;
using namespace bipo_train;

namespace {

// A minimal seeded window sampler over the shared sample clips (the real one is motion::Loader).
struct Windows {
  std::vector<torch::Tensor> clips;  // normalized [T, 263]
  std::mt19937_64 rng{42};
  torch::Tensor next(int batch, int window) {
    std::vector<torch::Tensor> out;
    for (int b = 0; b < batch; ++b) {
      const auto& c = clips[rng() % clips.size()];
      const int64_t start = static_cast<int64_t>(rng() % (c.size(0) - window + 1));
      out.push_back(c.slice(0, start, start + window));
    }
    return torch::stack(out);
  }
};

motion::Normalizer sample_norm() {
  return motion::Normalizer::load(bipo_test::data_path("humanml3d-samples/Mean.npy"),
                                  bipo_test::data_path("humanml3d-samples/Std.npy"));
}

std::vector<motion::FloatArray> sample_clips() {
  std::vector<motion::FloatArray> out;
  for (const char* id : {"012314", "011673", "M010655"})
    out.push_back(motion::read_npy_f32(
        bipo_test::data_path(std::string("humanml3d-samples/new_joint_vecs/") + id + ".npy")));
  return out;
}

VQConfig tiny() {
  VQConfig c = VQConfig::uniform(16, 16, 32);
  c.depth = 2;
  return c;
}

VQTrainOptions fast_options() {
  VQTrainOptions o;
  o.batch_size = 16;
  o.window = 32;
  o.warmup = 5;
  o.iterations = 115;
  o.lr = 5e-3;
  o.milestones = {100};
  o.gamma = 0.3;
  return o;
}

}  // namespace

TEST_CASE("vq training options validate each field", "[vq_train]") {
  CHECK_NOTHROW(VQTrainOptions().validate());
  auto bad = [](auto edit, const char* msg) {
    VQTrainOptions o;
    edit(o);
    CHECK_THROWS_WITH(o.validate(), Catch::Contains(msg));
  };
  bad([](VQTrainOptions& o) { o.batch_size = 0; }, "batch_size = 0");
  bad([](VQTrainOptions& o) { o.window = 30; }, "window = 30");
  bad([](VQTrainOptions& o) { o.warmup = -1; }, "warmup = -1");
  bad([](VQTrainOptions& o) { o.iterations = -1; }, "iterations = -1");
  bad([](VQTrainOptions& o) { o.lr = 0; }, "lr = 0");
  bad([](VQTrainOptions& o) { o.milestones = {5, 3}; }, "milestones = 5,3");
  bad([](VQTrainOptions& o) { o.gamma = 0; }, "gamma = 0");
  bad([](VQTrainOptions& o) { o.weight_decay = -1; }, "weight_decay = -1");
  bad([](VQTrainOptions& o) { o.beta1 = 1; }, "beta1 = 1");
  bad([](VQTrainOptions& o) { o.beta2 = -0.5; }, "beta2 = -0.5");
  bad([](VQTrainOptions& o) { o.commit = -1; }, "commit = -1");
  bad([](VQTrainOptions& o) { o.vel = -1; }, "vel = -1");
  bad([](VQTrainOptions& o) { o.recon = "huber"; }, "recon = huber");
  const auto o = fast_options();
  CHECK(VQTrainOptions::from_json(o.to_json()).to_json() == o.to_json());
}

TEST_CASE("vq learning rate follows the official warm-up and step decay", "[vq_train]") {
  torch::manual_seed(0);
  VQTrainOptions o;  // official defaults: warm-up 1000, milestone 200000, gamma 0.05
  Tokenizer tok(tiny(), motion::Normalizer{motion::FloatArray({263}), motion::FloatArray({263}, std::vector<float>(263, 1.f))});
  VQTrainer tr(tok, o);
  CHECK(tr.total_iterations() == 999 + 300000);
  CHECK(tr.lr_at(1) == Approx(2e-4 * 2 / 1001));
  CHECK(tr.lr_at(999) == Approx(2e-4 * 1000 / 1001));
  CHECK(tr.lr_at(1000) == Approx(2e-4 * 1000 / 1001));
  CHECK(tr.lr_at(999 + 200000) == Approx(2e-4 * 1000 / 1001));
  CHECK(tr.lr_at(999 + 200001) == Approx(2e-4 * 1000 / 1001 * 0.05));
}

TEST_CASE("a tiny vq-vae trained for a few dozen steps reconstructs much better", "[vq_train][golden]") {
  torch::manual_seed(1);
  Tokenizer tok(tiny(), sample_norm());
  Windows w;
  for (const auto& c : sample_clips()) w.clips.push_back(tok.normalize(to_tensor(c)));
  const auto opt = fast_options();
  VQTrainer tr(tok, opt);
  const auto val0 = tr.validate(sample_clips());
  std::vector<double> rec;
  while (!tr.done()) rec.push_back(tr.step(w.next(opt.batch_size, opt.window)).recon);
  const double first = (rec[0] + rec[1] + rec[2]) / 3, last = (rec.end()[-1] + rec.end()[-2] + rec.end()[-3]) / 3;
  WARN("recon " << first << " -> " << last);
  CHECK(last < first / 2);
  const auto val = tr.validate(sample_clips());
  WARN("val MPJPE " << val0.mpjpe_mm << " -> " << val.mpjpe_mm << " mm, L1 " << val.feature_l1);
  CHECK(val.mpjpe_mm < val0.mpjpe_mm);
  CHECK(val.n_clips == 3);
  int64_t poses = 0;
  for (const auto& c : sample_clips()) poses += c.dim(0) / tok.frames_per_token() * tok.frames_per_token();
  CHECK(val.n_poses == poses);
  // Removing each frame's root offset cannot add the trajectory's error back: the aligned
  // error stays finite and positive, and the validation is a pure function of the weights.
  CHECK(std::isfinite(val.mpjpe_aligned_mm));
  CHECK(val.mpjpe_aligned_mm > 0);
  const auto again = validate_tokenizer(tok, sample_clips());
  CHECK(again.mpjpe_aligned_mm == val.mpjpe_aligned_mm);
  CHECK(again.mpjpe_mm == val.mpjpe_mm);
}

TEST_CASE("vq training resumes exactly from the saved state", "[vq_train][golden]") {
  const auto dir = bipo_test::temp_dir("vq_resume");
  const auto opt = [] {
    auto o = fast_options();
    o.iterations = 6;
    o.milestones = {5};
    o.warmup = 3;
    o.batch_size = 4;
    return o;
  }();
  auto batches = [&] {
    torch::manual_seed(2);
    Tokenizer t(tiny(), sample_norm());
    Windows w;
    for (const auto& c : sample_clips()) w.clips.push_back(t.normalize(to_tensor(c)));
    std::vector<torch::Tensor> out;
    for (int i = 0; i < 8; ++i) out.push_back(w.next(opt.batch_size, opt.window));
    return out;
  }();
  // Run A: 8 steps straight. Run B: 4 steps, save, reload into a new process-like state, 4 more.
  torch::manual_seed(3);
  Tokenizer a(tiny(), sample_norm());
  VQTrainer ta(a, opt);
  for (int i = 0; i < 8; ++i) ta.step(batches[i]);
  torch::manual_seed(3);
  Tokenizer b(tiny(), sample_norm());
  {
    VQTrainer tb(b, opt);
    for (int i = 0; i < 4; ++i) tb.step(batches[i]);
    b.save(dir + "/last.tok");
    tb.save_state(dir + "/last.state");
  }
  Tokenizer c = Tokenizer::load(dir + "/last.tok");
  VQTrainer tc(c, opt);
  tc.load_state(dir + "/last.state");
  CHECK(tc.iteration() == 4);
  for (int i = 4; i < 8; ++i) tc.step(batches[i]);
  CHECK(c.update_hash() == a.update_hash());
}

TEST_CASE("retraining one part keeps every other part's weights, codebook and codes", "[vq_train]") {
  const std::string data = bipo_test::data_path("humanml3d-samples");
  bipo_test::ScopedTempDir dir("vq_parts");
  auto run = [&](const std::string& out, bipo::VQConfig cfg, std::vector<std::string> parts, std::string init) {
    VQRunOptions r;
    r.data = data, r.run_dir = dir / out, r.val_split = "test", r.val_clips = 2, r.eval_every = 3;
    r.config = std::move(cfg);
    r.train.batch_size = 2, r.train.window = 32, r.train.warmup = 2, r.train.iterations = 3;
    r.train.seed = 5, r.train.parts = std::move(parts), r.init = std::move(init);
    return run_vq_training(r);
  };
  auto cfg = [](int root, int width, int depth = 1) {
    auto c = VQConfig::uniform(root, width, 16);
    c.depth = depth;
    return c;
  };
  run("a", cfg(8, 8), {}, "");
  const std::string a_file = dir / "a/last.tok";
  // The Root retrained at another width; the other widths given here are replaced by the file's.
  run("b", cfg(16, 32), {"Root"}, a_file);
  Tokenizer a = Tokenizer::load(a_file), b = Tokenizer::load(dir / "b/last.tok");
  CHECK(b.config().parts[0].width == 16);
  for (int p = 1; p < b.config().n_parts(); ++p) CHECK(b.config().parts[p].width == 8);
  const auto& opts = b.train_info().at("options");
  CHECK(opts.at("parts") == nlohmann::json::array({"Root"}));
  CHECK(opts.at("init_hash") == a.hash());
  CHECK(VQTrainOptions::from_json(opts).parts == std::vector<std::string>{"Root"});
  // Bit for bit: every tensor of the kept parts.
  const auto sa = a.net()->named_parameters(true), sb = b.net()->named_parameters(true);
  int kept = 0, root = 0;
  for (const auto& kv : sb) {
    if (kv.key().find("_Root.") != std::string::npos) {
      ++root;
      continue;
    }
    CHECK(torch::equal(kv.value(), sa[kv.key()]));
    ++kept;
  }
  CHECK(kept > 0);
  CHECK(root > 0);
  for (int p = 1; p < 6; ++p)
    CHECK(torch::equal(b.net()->vqvae->quant[p]->codebook(), a.net()->vqvae->quant[p]->codebook()));
  // So the kept parts' codes of every clip are the old ones; the Root's are new.
  const auto ta = a.tokenize(sample_clips()), tb = b.tokenize(sample_clips());
  bool root_differs = false;
  for (size_t i = 0; i < ta.size(); ++i) {
    const int64_t L = ta[i].dim(1);
    REQUIRE(tb[i].dim(1) == L);
    for (int p = 0; p < 6; ++p)
      for (int64_t t = 0; t < L; ++t) {
        const size_t k = static_cast<size_t>(p * L + t);
        if (p == 0) root_differs = root_differs || ta[i].data[k] != tb[i].data[k];
        else CHECK(ta[i].data[k] == tb[i].data[k]);
      }
  }
  CHECK(root_differs);
  // Resuming needs no --init; naming another file than the one recorded is refused.
  {
    VQRunOptions r;
    r.data = data, r.run_dir = dir / "b", r.resume = true, r.val_split = "test", r.val_clips = 2;
    r.init = dir / "b/last.tok";
    CHECK_THROWS_WITH(run_vq_training(r), Catch::Contains("is not the tokenizer this run kept its parts from"));
  }
  CHECK_THROWS_WITH(run("c", cfg(8, 8), {"Root"}, ""), Catch::Contains("needs the tokenizer that holds the others (--init)"));
  CHECK_THROWS_WITH(run("c", cfg(8, 8), {}, a_file), Catch::Contains("name the parts to retrain (--parts)"));
  CHECK_THROWS_WITH(run("c", cfg(8, 8, 2), {"Root"}, a_file), Catch::Contains("depth is 1 there and 2 in this run"));
  CHECK_THROWS_WITH(run("c", cfg(8, 8), {"Head"}, a_file),
                    Catch::Contains("no part 'Head' (its parts: Root, R_Leg, L_Leg, Backbone, R_Arm, L_Arm)"));
  CHECK_THROWS_WITH(run("c", cfg(8, 8), {"Root", "Root"}, a_file), Catch::Contains("names a part twice"));
}

TEST_CASE("a trainer of some parts leaves the others untouched and reports them as not trained", "[vq_train]") {
  torch::manual_seed(4);
  Tokenizer tok(tiny(), sample_norm());
  Windows w;
  for (const auto& c : sample_clips()) w.clips.push_back(tok.normalize(to_tensor(c)));
  auto opt = fast_options();
  opt.parts = {"R_Arm", "L_Leg"};
  std::vector<torch::Tensor> before;
  for (const auto& t : tok.net()->parameters()) before.push_back(t.clone());
  for (const auto& b : tok.net()->buffers()) before.push_back(b.clone());
  VQTrainer tr(tok, opt);
  CHECK(tr.trained_parts() == std::vector<bool>{false, false, true, false, true, false});
  StepStats s;
  for (int i = 0; i < 3; ++i) s = tr.step(w.next(opt.batch_size, opt.window));
  for (int p = 0; p < 6; ++p) {
    CHECK(std::isnan(s.perplexity[p]) == !tr.trained_parts()[p]);
    CHECK((s.codes_used[p] < 0) == !tr.trained_parts()[p]);
  }
  std::vector<torch::Tensor> after;
  for (const auto& t : tok.net()->parameters()) after.push_back(t);
  for (const auto& b : tok.net()->buffers()) after.push_back(b);
  const auto names = [&] {
    std::vector<std::string> n;
    for (const auto& kv : tok.net()->named_parameters(true)) n.push_back(kv.key());
    for (const auto& kv : tok.net()->named_buffers(true)) n.push_back(kv.key());
    return n;
  }();
  REQUIRE(names.size() == after.size());
  int changed = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    const bool trained = names[i].find("_R_Arm.") != std::string::npos || names[i].find("_L_Leg.") != std::string::npos;
    if (trained) changed += !torch::equal(before[i], after[i]);
    else CHECK(torch::equal(before[i], after[i]));
  }
  CHECK(changed > 0);
}

TEST_CASE("root_trajectory integrates the root path as recover_joints does", "[vq_train]") {
  const auto clips = sample_clips();
  std::vector<torch::Tensor> rows;
  int64_t T = clips[0].dim(0);
  for (const auto& c : clips) T = std::min(T, c.dim(0));
  for (const auto& c : clips) rows.push_back(to_tensor(c).slice(0, 0, T));
  const auto path = root_trajectory(torch::stack(rows).to(torch::kFloat64));
  REQUIRE(path.sizes() == torch::IntArrayRef({static_cast<int64_t>(clips.size()), T, 2}));
  double worst = 0, longest = 0;
  for (size_t i = 0; i < clips.size(); ++i) {
    const auto j = motion::recover_joints(clips[i]);  // [T, 22, 3], root joint 0
    for (int64_t t = 0; t < T; ++t) {
      const double x = j.data[static_cast<size_t>(t * 66)], z = j.data[static_cast<size_t>(t * 66 + 2)];
      worst = std::max({worst, std::abs(path[i][t][0].item<double>() - x), std::abs(path[i][t][1].item<double>() - z)});
      longest = std::max(longest, std::hypot(x, z));
    }
  }
  INFO("longest excursion " << longest << " m");
  CHECK(longest > 0.5);  // the clips go somewhere, so a wrong rotation would show
  CHECK(worst < 1e-5);
  // A trainer with the loss trains, and its statistic is the trajectory error in metres.
  torch::manual_seed(6);
  Tokenizer tok(tiny(), sample_norm());
  Windows w;
  for (const auto& c : clips) w.clips.push_back(tok.normalize(to_tensor(c)));
  auto opt = fast_options();
  opt.traj = 1.0;
  CHECK(VQTrainOptions::from_json(opt.to_json()).traj == 1.0);
  VQTrainer tr(tok, opt);
  const auto s = tr.step(w.next(opt.batch_size, opt.window));
  CHECK(s.traj > 0);
  CHECK(s.loss > s.recon + s.traj * 0.99);
  auto bad = fast_options();
  bad.traj = -1;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("traj = -1"));
}
