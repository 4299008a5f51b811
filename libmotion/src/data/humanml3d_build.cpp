// The AMASS -> HumanML3D recipe (motion/humanml3d_build.h).
#include "motion/data/humanml3d_build.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <thread>

#include "motion/data/amass.h"
#include "motion/core/error.h"
#include "motion/core/features.h"
#include "motion/io/file.h"
#include "motion/data/normalize.h"
#include "motion/io/npy.h"
#include "motion/io/zip.h"

namespace motion {
namespace {

namespace fs = std::filesystem;

std::string strip_pose_data(const std::string& source_path) {
  std::string p = source_path;
  for (const std::string pre : {"./pose_data/", "pose_data/"})
    if (p.rfind(pre, 0) == 0) return p.substr(pre.size());
  return p;
}

void make_dirs(const fs::path& p) {
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw Error("cannot create '" + p.string() + "': " + ec.message());
}

FloatArray to_float(const DoubleArray& a) {
  FloatArray f(a.shape);
  for (size_t i = 0; i < a.data.size(); ++i) f.data[i] = static_cast<float>(a.data[i]);
  return f;
}

DoubleArray first_joints(const DoubleArray& j, int64_t n) {
  const int64_t T = j.dim(0), J = j.dim(1);
  DoubleArray out({T, n, 3});
  for (int64_t t = 0; t < T; ++t)
    std::copy(j.ptr() + t * J * 3, j.ptr() + t * J * 3 + n * 3, out.ptr() + t * n * 3);
  return out;
}

}  // namespace

std::string amass_source_file(const std::string& source_path, const std::string& amass_dir) {
  std::string rel = strip_pose_data(source_path);
  if (rel.size() > 4 && rel.compare(rel.size() - 4, 4, ".npy") == 0) rel = rel.substr(0, rel.size() - 4) + ".npz";
  return (fs::path(amass_dir) / rel).string();
}

std::string humanact12_source_file(const std::string& source_path, const std::string& humanact12_dir) {
  std::string rel = strip_pose_data(source_path);
  if (rel.rfind("humanact12/", 0) == 0) rel = rel.substr(11);
  return (fs::path(humanact12_dir) / rel).string();
}

void HumanML3DBuildOptions::validate() const {
  auto need = [](const std::string& v, const char* field) {
    if (v.empty()) throw Error(std::string("humanml3d build: ") + field + " is empty");
  };
  need(amass_dir, "amass_dir");
  need(smplh_dir, "smplh_dir");
  need(index_csv, "index_csv");
  need(out_dir, "out_dir");
  if (threads < 1 || threads > 256)
    throw Error("humanml3d build: threads = " + std::to_string(threads) + ", expected 1..256");
}

HumanML3DBuildReport build_humanml3d(const HumanML3DBuildOptions& opt,
                                     const std::function<void(int64_t, int64_t)>& progress) {
  opt.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path out(opt.out_dir);
  const fs::path cache = opt.pose_cache.empty() ? out / "pose_data" : fs::path(opt.pose_cache);
  for (const char* sub : {"new_joint_vecs", "new_joints", "texts"}) make_dirs(out / sub);
  if (opt.write_raw_joints) make_dirs(out / "joints");

  const BodyModel male = BodyModel::load_npz((fs::path(opt.smplh_dir) / "male" / "model.npz").string());
  const BodyModel female = BodyModel::load_npz((fs::path(opt.smplh_dir) / "female" / "model.npz").string());
  const std::vector<IndexRow> rows = read_index_csv(opt.index_csv);

  // Rows grouped by source, so every sequence is posed once.
  std::map<std::string, std::vector<size_t>> groups;
  for (size_t i = 0; i < rows.size(); ++i) groups[rows[i].source_path].push_back(i);
  std::vector<std::pair<std::string, std::vector<size_t>>> work(groups.begin(), groups.end());

  HumanML3DBuildReport rep;
  rep.n_rows = static_cast<int64_t>(rows.size());
  std::mutex mu;
  std::atomic<size_t> next{0};
  std::atomic<int64_t> done{0};
  std::exception_ptr fatal;
  std::vector<std::string> written;

  auto pose_data_of = [&](const std::string& source, bool* found) -> DoubleArray {
    *found = true;
    if (is_humanact12(source)) {
      if (opt.humanact12_dir.empty()) return *found = false, DoubleArray();
      const std::string f = humanact12_source_file(source, opt.humanact12_dir);
      if (!fs::exists(f)) return *found = false, DoubleArray();
      return read_npy_f64(f);
    }
    const fs::path cached = cache / strip_pose_data(source);
    if (fs::exists(cached)) return read_npy_f64(cached.string());
    const std::string npz = amass_source_file(source, opt.amass_dir);
    if (!fs::exists(npz)) return *found = false, DoubleArray();
    bool has_motion = false;
    const AmassSequence seq = AmassSequence::load_npz(npz, &has_motion);
    if (!has_motion) throw Error("'" + npz + "' has no motion (mocap_framerate)");
    DoubleArray pose = amass_to_pose(seq, male, female);
    make_dirs(cached.parent_path());
    write_npy(cached.string(), pose);
    return pose;
  };

  auto worker = [&]() {
    for (;;) {
      const size_t g = next.fetch_add(1);
      if (g >= work.size()) return;
      const auto& [source, idx] = work[g];
      try {
        bool found = false;
        DoubleArray pose;
        try {
          pose = pose_data_of(source, &found);
        } catch (const std::exception& e) {
          std::lock_guard<std::mutex> lock(mu);
          for (size_t i : idx) rep.failed.push_back(rows[i].new_name + ": " + e.what());
          continue;
        }
        if (!found) {
          std::lock_guard<std::mutex> lock(mu);
          rep.missing_sources.push_back(source);
          continue;
        }
        for (size_t i : idx) {
          const IndexRow& row = rows[i];
          std::string id = row.new_name;
          if (id.size() > 4 && id.compare(id.size() - 4, 4, ".npy") == 0) id = id.substr(0, id.size() - 4);
          try {
            const DoubleArray clip = segment_clip(pose, row);
            const DoubleArray mirrored = mirror_raw_joints(clip);
            for (int m = 0; m < 2; ++m) {
              const std::string name = (m ? "M" : "") + id;
              const DoubleArray& raw = m ? mirrored : clip;
              if (opt.write_raw_joints) write_npy((out / "joints" / (name + ".npy")).string(), raw);
              const FloatArray feats = to_float(extract_features(first_joints(raw, 22)));
              write_npy((out / "new_joint_vecs" / (name + ".npy")).string(), feats);
              write_npy((out / "new_joints" / (name + ".npy")).string(), recover_joints(feats));
              std::lock_guard<std::mutex> lock(mu);
              written.push_back(name);
            }
          } catch (const std::exception& e) {
            // The reference's main loop skips a clip that raises; so do we, and say so.
            std::lock_guard<std::mutex> lock(mu);
            rep.failed.push_back(id + ": " + e.what());
          }
        }
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!fatal) fatal = std::current_exception();
        return;
      }
      const int64_t d = done.fetch_add(1) + 1;
      if (progress) {
        std::lock_guard<std::mutex> lock(mu);
        progress(d, static_cast<int64_t>(work.size()));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < opt.threads; ++t) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
  if (fatal) std::rethrow_exception(fatal);
  std::sort(written.begin(), written.end());
  std::sort(rep.missing_sources.begin(), rep.missing_sources.end());
  std::sort(rep.failed.begin(), rep.failed.end());
  rep.n_clips = static_cast<int64_t>(written.size());
  if (written.empty()) throw Error("humanml3d build: no clip was built (check amass_dir and index_csv)");

  // Mean/Std over every feature file, as cal_mean_variance (files with NaN are skipped).
  StatsAccumulator stats(263);
  for (const auto& id : written) {
    const FloatArray f = read_npy_f32((out / "new_joint_vecs" / (id + ".npy")).string());
    if (std::all_of(f.data.begin(), f.data.end(), [](float v) { return std::isfinite(v); })) stats.add(f);
  }
  stats.finish().save((out / "Mean.npy").string(), (out / "Std.npy").string());

  // Texts: texts.zip (texts/<id>.txt entries) or a folder.
  if (!opt.texts.empty()) {
    if (file_extension(opt.texts) == ".zip") {
      const ZipReader zip = ZipReader::open(opt.texts);
      for (const auto& e : zip.entries()) {
        const fs::path name = fs::path(e.name).filename();
        if (name.extension() != ".txt") continue;
        const std::vector<uint8_t> b = zip.read(e);
        write_file_atomic((out / "texts" / name).string(), b.data(), b.size());
      }
    } else {
      for (const auto& e : fs::directory_iterator(opt.texts))
        if (e.path().extension() == ".txt") fs::copy_file(e.path(), out / "texts" / e.path().filename(), fs::copy_options::overwrite_existing);
    }
  }
  if (!opt.splits_dir.empty())
    for (const char* s : {"train.txt", "val.txt", "test.txt", "train_val.txt", "all.txt"}) {
      const fs::path src = fs::path(opt.splits_dir) / s;
      if (fs::exists(src)) fs::copy_file(src, out / s, fs::copy_options::overwrite_existing);
    }
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace motion
