// Record-level motion editing: token, feature or joint records in, edited records out. This is
// what motion-edit (and the Python module) call; bipo/edit.h is the token-level core under it.
//
// A feature or joint input is tokenized with the model's tokenizer (joints become their
// features first). The regenerated windows come from a paper task or from frame windows; only
// the chosen parts are regenerated. Output records are features (the input's frames outside the
// edit, cross-faded into the decoded edit over `crossfade` frames inside each border), joints
// (the same, recovered), or tokens. meta["edits"] marks the edited frames and parts, and
// meta["editor"] names the model, the seed and the caption of the edit.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "bipo/edit.h"
#include "bipo/generate.h"
#include "bipo/model.h"
#include "bipo/text_encoder.h"
#include "motion/core/record.h"

namespace bipo {

// What generation and editing write: unnormalized features [T, 263] (what motion-render
// reads), joint positions [T, 22, 3], or the token records [6, L].
enum class MotionOutput { kFeatures, kJoints, kTokens };
// "features", "joints", "tokens"; throws bipo::Error listing them.
MotionOutput parse_motion_output(const std::string& name);

// A decoded record for `source` (a token record): features, or the joints they recover
// (output must not be kTokens). fps, captions and meta are the source's, without "n_frames".
motion::Record decoded_record(const motion::Record& source, const motion::FloatArray& features,
                              MotionOutput output);

// Condition vectors from a .npy (N, D), float. `dim` > 0 requires D == dim. Throws bipo::Error
// naming the file and both shapes.
torch::Tensor read_condition_rows(const std::string& path, int64_t dim = 0);

struct EditorOptions {
  // What to regenerate: a paper task or frame windows [a, b) (exactly one of the two).
  std::optional<EditTask> task;
  std::vector<std::pair<int64_t, int64_t>> frames;
  std::vector<std::string> parts;    // part names to regenerate ("L_Arm", ...); empty = all six
  bool allow_length_change = false;  // prefix only: the model decides where the motion ends
  std::string text;                  // the caption of every edit; "" = each record's first caption
  // Condition rows [N, clip_dim] instead of text: row i for input record i, or one row for all.
  torch::Tensor conditions;
  std::string conditions_name = "conditions";  // names them in errors (the .npy path)
  SampleOptions sample;  // greedy, temperature, top_k, refine; the seeds are set per record
  // Input record i samples from its own streams, seeded with record_seed(seed, first_index + i)
  // (bipo/generator.h): the same whatever the batch size or the shard.
  uint64_t seed = 0;
  int64_t first_index = 0;  // the place of the first record added in the whole input
  MotionOutput output = MotionOutput::kFeatures;
  int crossfade = 4;   // 0..200 frames
  int64_t batch = 32;  // records edited together (>= 1)

  // Throws bipo::Error naming the field: no task and no frames (or both), unknown parts,
  // allow_length_change without the prefix task, crossfade or batch out of range, an empty or
  // overlong text. Frame windows are checked against each motion's length when it is added.
  void validate() const;
};

class Editor {
 public:
  // `text` may be null when options.conditions is set. A model without its tokenizer edits and
  // writes tokens only. Throws bipo::Error on bad options or a condition dim that is not the
  // model's clip_dim.
  Editor(Model model, std::shared_ptr<TextEncoder> text, EditorOptions options);

  // Queues one record (tokens of the model's tokenizer, unnormalized features or joints).
  // `what` names it in errors ("'in.bipo': record 3 ('x')"); bad records throw bipo::Error
  // "<what>: <reason>". Returns the edited records of a batch once `batch` are queued, else
  // nothing; records come out in input order.
  std::vector<motion::Record> add(motion::Record record, const std::string& what);
  // Edits whatever is queued.
  std::vector<motion::Record> finish();
  // One record on its own (its own batch of one); throws while records are queued.
  motion::Record edit(motion::Record record, const std::string& what = "record");

  const Model& model() const { return model_; }

 private:
  struct Item {
    motion::Record source;
    bool features_in = false;
    motion::FloatArray original;  // features input: [T, 263] as read
    int64_t n_frames = 0;         // frames of the input motion (4 M for tokens)
    EditRequest request;
    std::string caption;
    torch::Tensor condition;  // [clip_dim] with conditions
    int64_t index = 0;        // the record's place in the whole input
  };
  std::vector<motion::Record> flush();

  Model model_;
  std::shared_ptr<TextEncoder> text_;
  EditorOptions opts_;
  std::vector<int> part_ids_;
  std::vector<Item> pending_;
  int64_t n_added_ = 0;
};

}  // namespace bipo
