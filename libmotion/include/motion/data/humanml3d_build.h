// Builds the HumanML3D dataset from the user's downloads, in C++ (data_recipes/humanml3d/):
// AMASS .npz -> pose_data (motion/amass.h) -> index.csv clips and their M mirrors -> joints/
// -> new_joint_vecs/ (motion::extract_features) and new_joints/ (motion::recover_joints) ->
// Mean.npy / Std.npy, texts/ and the split files.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace motion {

struct HumanML3DBuildOptions {
  std::string amass_dir;       // AMASS root: <amass_dir>/<dataset>/<subject>/<seq>_poses.npz
  std::string smplh_dir;       // SMPL-H: <smplh_dir>/male/model.npz and female/model.npz
  std::string index_csv;       // HumanML3D's index.csv
  std::string humanact12_dir;  // HumanML3D's pose_data/humanact12 (unzipped); "" skips its rows
  std::string texts;           // HumanML3D's texts.zip, or a folder of <id>.txt
  std::string splits_dir;      // folder with train.txt, val.txt, test.txt, train_val.txt, all.txt
  std::string pose_cache;      // amass_to_pose results; "" = <out_dir>/pose_data
  std::string out_dir;
  int threads = 2;
  bool write_raw_joints = true;  // <out_dir>/joints/<id>.npy, as HumanML3D's joints/ folder
  void validate() const;         // throws motion::Error naming the bad field
};

struct HumanML3DBuildReport {
  int64_t n_rows = 0;            // index.csv rows
  int64_t n_clips = 0;           // feature files written (originals + M copies)
  std::vector<std::string> missing_sources;  // sources not found (their rows are skipped)
  std::vector<std::string> failed;           // "<id>: <reason>" (skipped, as the reference)
  double seconds = 0.0;
};

HumanML3DBuildReport build_humanml3d(const HumanML3DBuildOptions& opt,
                                     const std::function<void(int64_t, int64_t)>& progress = {});

// Where index.csv's source_path ("./pose_data/KIT/3/x_poses.npy") comes from: the AMASS .npz
// (<amass_dir>/KIT/3/x_poses.npz), or for HumanAct12 rows the shipped .npy
// (<humanact12_dir>/humanact12/<name>.npy).
std::string amass_source_file(const std::string& source_path, const std::string& amass_dir);
std::string humanact12_source_file(const std::string& source_path, const std::string& humanact12_dir);

}  // namespace motion
