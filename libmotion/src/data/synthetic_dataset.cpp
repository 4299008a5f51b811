// Writes the synthetic dataset in the HumanML3D layout (motion/synthetic.h, spec section 9).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "motion/core/error.h"
#include "motion/data/dataset.h"
#include "motion/core/features.h"
#include "motion/data/h5pack.h"
#include "motion/io/file.h"
#include "motion/core/mirror.h"
#include "motion/data/normalize.h"
#include "motion/io/npy.h"
#include "motion/data/synthetic.h"
#include "synthetic_internal.h"

namespace motion {
namespace synth {
namespace {

namespace fs = std::filesystem;

constexpr int kDatasetVersion = 1;

std::string clip_id(int64_t i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06lld", static_cast<long long>(i));
  return buf;
}

FloatArray to_float(const DoubleArray& a) {
  FloatArray f(a.shape);
  for (size_t i = 0; i < a.data.size(); ++i) f.data[i] = static_cast<float>(a.data[i]);
  return f;
}

void write_text(const std::string& path, const std::string& text) {
  write_file_atomic(path, text.data(), text.size());
}

std::string captions_text(const std::vector<Caption>& caps) {
  std::string s;
  for (const auto& c : caps) s += format_caption_line(c) + "\n";
  return s;
}

// Features, recovered joints and captions of one clip, written under `root`.
int64_t write_clip(const std::string& root, const std::string& id, const DoubleArray& joints,
                   const std::vector<Caption>& caps) {
  const FloatArray feats = to_float(extract_features(joints));
  const FloatArray rec = recover_joints(feats);
  write_npy(root + "/new_joint_vecs/" + id + ".npy", feats);
  write_npy(root + "/new_joints/" + id + ".npy", rec);
  write_text(root + "/texts/" + id + ".txt", captions_text(caps));
  return feats.dim(0);
}

void write_ids(const std::string& path, std::vector<std::string> ids) {
  std::sort(ids.begin(), ids.end());
  std::string s;
  for (const auto& id : ids) s += id + "\n";
  write_text(path, s);
}

}  // namespace

void SynthOptions::validate() const {
  if (out_dir.empty()) throw Error("synthetic dataset: out_dir is empty");
  if (n_clips < 1 || n_clips > 1000000)
    throw Error("synthetic dataset: n_clips = " + std::to_string(n_clips) + ", expected 1..1000000");
  if (threads < 1 || threads > 256)
    throw Error("synthetic dataset: threads = " + std::to_string(threads) + ", expected 1..256");
  if (!(train_fraction >= 0 && val_fraction >= 0 && train_fraction + val_fraction <= 1.0))
    throw Error("synthetic dataset: train_fraction + val_fraction = " +
                std::to_string(train_fraction + val_fraction) + ", expected fractions in [0, 1]");
}

SynthOptions SynthOptions::small() {
  SynthOptions o;
  o.n_clips = 48;
  return o;
}

SynthReport build_dataset(const SynthOptions& opt,
                          const std::function<void(int64_t, int64_t)>& progress) {
  opt.validate();
  const auto t_start = std::chrono::steady_clock::now();
  const std::string root = opt.out_dir;
  for (const char* sub : {"new_joint_vecs", "new_joints", "texts"}) {
    std::error_code ec;
    fs::create_directories(fs::path(root) / sub, ec);
    if (ec) throw Error("synthetic dataset: cannot create '" + (fs::path(root) / sub).string() + "': " + ec.message());
  }

  const int64_t n = opt.n_clips;
  std::vector<int64_t> rows(n, 0), rows_m(n, 0);
  std::vector<std::string> family_of(n);
  std::atomic<int64_t> next{0}, done{0};
  std::mutex err_mutex, progress_mutex;
  std::exception_ptr error;
  auto worker = [&]() {
    for (;;) {
      const int64_t i = next.fetch_add(1);
      if (i >= n) return;
      {
        std::lock_guard<std::mutex> lock(err_mutex);
        if (error) return;
      }
      const std::string id = clip_id(i);
      try {
        // Families take turns so every family gets n / 26 clips.
        const Family f = static_cast<Family>(i % kNumFamilies);
        const ClipSpec spec = sample_clip(f, mix_seed(opt.seed, static_cast<uint64_t>(i)));
        family_of[i] = family_name(f);
        const DoubleArray joints = generate_joints(spec);
        const std::vector<Caption> caps = make_captions(spec);
        rows[i] = write_clip(root, id, joints, caps);
        if (opt.mirror) {
          // As HumanML3D: mirror the raw joints, then run the whole feature pipeline.
          std::vector<Caption> mcaps = caps;
          for (auto& c : mcaps) {
            c.text = mirror_caption(c.text);
            for (auto& t : c.tokens) t = mirror_caption(t);
          }
          rows_m[i] = write_clip(root, "M" + id, mirror_joints(joints), mcaps);
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(err_mutex);
        if (!error) {
          try {
            rethrow_with_context("synthetic clip " + id + " (" + family_name(static_cast<Family>(i % kNumFamilies)) + ")", e);
          } catch (...) {
            error = std::current_exception();
          }
        }
        return;
      }
      const int64_t d = done.fetch_add(1) + 1;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(d, n);
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::min<int64_t>(opt.threads, n); ++t) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);

  // Splits: a seeded shuffle of the originals; each M copy goes with its original.
  std::vector<int64_t> order(n);
  for (int64_t i = 0; i < n; ++i) order[i] = i;
  Rng r(opt.seed ^ 0x5B11755EEDull);
  for (int64_t i = n - 1; i > 0; --i) std::swap(order[i], order[r.next() % static_cast<uint64_t>(i + 1)]);
  const int64_t n_train = static_cast<int64_t>(std::llround(opt.train_fraction * n));
  const int64_t n_val = std::min(n - n_train, static_cast<int64_t>(std::llround(opt.val_fraction * n)));
  std::vector<std::string> train, val, test, all;
  for (int64_t k = 0; k < n; ++k) {
    const int64_t i = order[k];
    auto& split = k < n_train ? train : (k < n_train + n_val ? val : test);
    split.push_back(clip_id(i));
    if (opt.mirror) split.push_back("M" + clip_id(i));
  }
  all = train;
  all.insert(all.end(), val.begin(), val.end());
  all.insert(all.end(), test.begin(), test.end());
  std::vector<std::string> train_val = train;
  train_val.insert(train_val.end(), val.begin(), val.end());
  write_ids(root + "/train.txt", train);
  write_ids(root + "/val.txt", val);
  write_ids(root + "/test.txt", test);
  write_ids(root + "/train_val.txt", train_val);
  write_ids(root + "/all.txt", all);

  // Statistics over every feature file, originals and M copies, in id order (deterministic).
  StatsAccumulator stats(263);
  std::vector<std::string> ids = all;
  std::sort(ids.begin(), ids.end());
  for (const auto& id : ids) stats.add(read_npy_f32(root + "/new_joint_vecs/" + id + ".npy"));
  stats.finish().save(root + "/Mean.npy", root + "/Std.npy");

  if (opt.write_h5) write_pack(Dataset(root), root + "/synthetic.h5", "all");

  SynthReport rep;
  rep.n_clips = static_cast<int64_t>(ids.size());
  for (int64_t i = 0; i < n; ++i) rep.n_rows += rows[i] + rows_m[i];

  nlohmann::json meta = {{"format", "bipo-motion synthetic dataset"},
                         {"version", kDatasetVersion},
                         {"seed", opt.seed},
                         {"n_clips", n},
                         {"mirror", opt.mirror},
                         {"fps", kFps},
                         {"n_rows", rep.n_rows}};
  nlohmann::json fam = nlohmann::json::object();
  for (int64_t i = 0; i < n; ++i) fam[clip_id(i)] = family_of[i];
  meta["families"] = fam;
  write_text(root + "/synthetic.json", meta.dump(1) + "\n");

  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return rep;
}

}  // namespace synth
}  // namespace motion
