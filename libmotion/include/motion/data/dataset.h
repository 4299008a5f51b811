// HumanML3D-layout dataset folders (spec section 9): new_joint_vecs/, new_joints/, texts/,
// Mean.npy, Std.npy and the split files. KIT-ML uses the same layout at 12.5 fps.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "motion/core/array.h"

namespace motion {

// One line of texts/<id>.txt: caption#tokens#start#end.
struct Caption {
  std::string text;                 // the sentence
  std::vector<std::string> tokens;  // "word/POS" entries
  double start = 0.0, end = 0.0;    // seconds; 0, 0 = the whole clip (NaN reads as 0)
};

// Parses one texts/ line. Throws motion::Error naming `what` and the field on a bad line.
Caption parse_caption_line(const std::string& line, const std::string& what);
std::string format_caption_line(const Caption& c);
// Reads a whole texts/<id>.txt file.
std::vector<Caption> read_captions(const std::string& path);

// True when `path` is a folder with a new_joint_vecs/ subfolder.
bool is_dataset_folder(const std::string& path);

class Dataset {
 public:
  // Opens a dataset folder. Throws if it lacks new_joint_vecs/. fps: 12.5 when the features
  // (Mean.npy, else the first feature file) are 251-dim (KIT-ML), else 20.
  explicit Dataset(std::string root);
  const std::string& root() const { return root_; }
  double fps() const { return fps_; }  // 20 for HumanML3D, 12.5 for KIT (detected from the layout)

  // Ids of a split: "train", "val", "test", "train_val", "all" (the split file), or every
  // feature file (sorted) when the split file does not exist and split == "all". Ids whose
  // new_joint_vecs/<id>.npy is absent are skipped, as HumanML3D's loaders do, and appended to
  // `missing` when given. Throws on an unknown split name or a missing split file.
  std::vector<std::string> split_ids(const std::string& split,
                                     std::vector<std::string>* missing = nullptr) const;
  FloatArray features(const std::string& id) const;  // new_joint_vecs/<id>.npy [N, D]
  FloatArray joints(const std::string& id) const;    // new_joints/<id>.npy [N, J, 3]
  std::vector<Caption> captions(const std::string& id) const;  // empty if no texts/<id>.txt
  bool has_stats() const;
  std::string mean_path() const;  // root/Mean.npy
  std::string std_path() const;

 private:
  std::string root_;
  double fps_ = 20.0;
};

}  // namespace motion
