// Training the built-in text encoder (bipo/builtin_text.h): TMR-style contrastive learning.
// A small motion encoder (linear, 4-frame average pooling, bidirectional GRU, linear) and the text
// model map a batch of (motion, caption) pairs to unit vectors; the loss is the symmetric InfoNCE
// over the batch's cosine similarities divided by a temperature. Captions that are identical within
// a batch are not used as negatives of each other.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <string>
#include <vector>

#include "bipo/builtin_text.h"
#include "bipo/dist.h"

namespace bipo {

struct TextMotionPair {
  std::string id;        // clip id (for messages)
  std::string caption;   // one caption of the clip
  torch::Tensor motion;  // [T, D] float32, normalized features
};

// Reads a HumanML3D-layout folder: the ids of `split`.txt, new_joint_vecs/<id>.npy normalized
// with Mean.npy / Std.npy, and every caption line of texts/<id>.txt (caption#tokens#start#end;
// a non-zero start/end crops the clip at `fps`). Clips without texts or shorter than
// `min_frames` are skipped. Throws bipo::Error naming the file on bad data.
std::vector<TextMotionPair> load_text_motion_pairs(const std::string& root,
                                                   const std::string& split, double fps = 20.0,
                                                   int64_t min_frames = 8);

struct TextTrainOptions {
  int epochs = 40;
  int batch_size = 64;
  double lr = 1e-3;
  double temperature = 0.07;
  int min_count = 1;          // vocabulary: words seen at least this often
  double word_dropout = 0.1;  // probability of replacing a word by <unk> (trains the unk path)
  int64_t max_frames = 196;   // longer motions are randomly cropped
  int64_t embed_dim = 128;
  int64_t hidden = 128;
  int64_t motion_hidden = 128;
  int64_t out_dim = 512;
  uint64_t seed = 1234;
  void validate() const;  // bipo::Error quoting the bad field
};

class MotionEncoderImpl : public torch::nn::Module {
 public:
  static constexpr int64_t kPool = 4;  // frames averaged per GRU step
  MotionEncoderImpl(int64_t feature_dim, int64_t hidden, int64_t out_dim);
  // x: [B, T, D], lengths: [B] -> [B, out_dim] unit rows
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& lengths);
  torch::nn::Linear input{nullptr};
  torch::nn::GRU gru{nullptr};
  torch::nn::Linear proj{nullptr};
};
TORCH_MODULE(MotionEncoder);

struct TextTrainResult {
  BuiltinTextModel text{nullptr};
  MotionEncoder motion{nullptr};
  WordVocab vocab;
  std::vector<double> epoch_loss;
};

// Deterministic for a given seed and thread count. `on_epoch(epoch, mean_loss)` is called after
// each epoch when set.
//
// With `dist` (bipo/dist.h), data-parallel and the same training as one process: every rank
// walks the same shuffled global batches of batch_size, encodes its rank_slice of each batch's
// rows, and all-gathers the embeddings, so the InfoNCE loss sees every row's negatives; the
// gradients are summed over the ranks. The random draws do not depend on the world size: the
// epoch's shuffle comes from (seed, epoch), and a row's crop and word dropout from (seed, epoch,
// position in the epoch). Rank 0's initial weights are broadcast.
TextTrainResult train_builtin_text(const std::vector<TextMotionPair>& pairs,
                                   const TextTrainOptions& options,
                                   const std::function<void(int, double)>& on_epoch = {},
                                   DistGroup* dist = nullptr);

// Saves the text model (and the motion encoder under "motion_encoder.") as builtin weights.
void save_text_train_result(const std::string& path, TextTrainResult& result,
                            const std::map<std::string, std::string>& metadata = {});
// The motion encoder saved beside a builtin text model (bipo::Error when the file has none).
MotionEncoder load_motion_encoder(const BuiltinTextWeights& weights);

struct RetrievalScores {
  int64_t n = 0;
  double top1 = 0, top3 = 0;
  double chance_top1 = 0;  // 1 / number of distinct captions
};
// Motion -> text retrieval: each pair's motion ranks the distinct captions of `pairs` by cosine
// similarity; a hit@k is the pair's own caption among the first k.
RetrievalScores text_retrieval(BuiltinTextModel& text, const WordVocab& vocab,
                               MotionEncoder& motion, const std::vector<TextMotionPair>& pairs);

}  // namespace bipo
