#include "bipo/evaluator.h"

#include <fmt/format.h>

#include <filesystem>

#include "bipo/error.h"
#include "bipo/threads.h"

namespace bipo {

namespace {

namespace nn = torch::nn;
namespace rnn = torch::nn::utils::rnn;

std::string shape_of(const torch::Tensor& t) {
  std::string s = "[";
  for (int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
  return s + "]";
}

nn::Sequential co_head(int64_t hidden, int64_t output) {
  return nn::Sequential(nn::Linear(hidden * 2, hidden),
                        nn::LayerNorm(nn::LayerNormOptions({hidden}).eps(1e-5)),
                        nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2)),
                        nn::Linear(hidden, output));
}

// Lengths as a CPU int64 vector after checking 1 <= len <= max.
torch::Tensor check_lengths(const torch::Tensor& lengths, int64_t batch, int64_t max_len,
                            const char* what) {
  if (lengths.dim() != 1 || lengths.size(0) != batch)
    throw Error(fmt::format("{}: expected lengths [{}], got {}", what, batch, shape_of(lengths)));
  auto l = lengths.to(torch::kCPU, torch::kInt64).contiguous();
  const int64_t* p = l.data_ptr<int64_t>();
  for (int64_t i = 0; i < batch; ++i)
    if (p[i] < 1 || p[i] > max_len)
      throw Error(fmt::format("{}: length {} of sample {} is outside [1, {}]", what, p[i], i,
                              max_len));
  return l;
}

// Bidirectional GRU over the first lengths[b] steps from the learned initial state; returns the
// final states concatenated [forward, backward] -> [B, 2H] in input order.
torch::Tensor bigru_last(nn::GRU& gru, const torch::Tensor& hidden, const torch::Tensor& x,
                         const torch::Tensor& lengths) {
  const int64_t b = x.size(0);
  auto h0 = hidden.repeat({1, b, 1});  // [2, B, H]
  auto packed = rnn::pack_padded_sequence(x, lengths, /*batch_first=*/true,
                                          /*enforce_sorted=*/false);
  auto out = gru->forward_with_packed_input(packed, h0);
  const auto& last = std::get<1>(out);  // [2, B, H], unsorted back to input order
  return torch::cat({last[0], last[1]}, -1);
}

}  // namespace

void EvaluatorConfig::validate() const {
  auto positive = [](int64_t v, const char* name) {
    if (v <= 0) throw Error(fmt::format("evaluator config: {} must be > 0, got {}", name, v));
  };
  if (dim_pose <= 4)
    throw Error(fmt::format("evaluator config: dim_pose must be > 4, got {}", dim_pose));
  positive(dim_word, "dim_word");
  positive(dim_pos_ohot, "dim_pos_ohot");
  positive(dim_text_hidden, "dim_text_hidden");
  positive(dim_coemb_hidden, "dim_coemb_hidden");
  positive(dim_movement_enc_hidden, "dim_movement_enc_hidden");
  positive(dim_movement_latent, "dim_movement_latent");
  positive(dim_motion_hidden, "dim_motion_hidden");
  if (unit_length != 4)
    throw Error(fmt::format(
        "evaluator config: unit_length must be 4 (two stride-2 convolutions), got {}",
        unit_length));
  positive(max_text_len, "max_text_len");
  if (max_motion_length <= 0 || max_motion_length % unit_length != 0)
    throw Error(fmt::format(
        "evaluator config: max_motion_length must be a positive multiple of {}, got {}",
        unit_length, max_motion_length));
}

EvaluatorConfig EvaluatorConfig::from_state_dict(const StateDict& sd) {
  auto get = [&sd](const std::string& key, int64_t dims) -> const torch::Tensor& {
    auto it = sd.find(key);
    if (it == sd.end()) throw Error(fmt::format("evaluator weights: missing '{}'", key));
    if (it->second.dim() != dims)
      throw Error(fmt::format("evaluator weights: '{}' should have {} dims, got {}", key, dims,
                              shape_of(it->second)));
    return it->second;
  };
  EvaluatorConfig c;
  const auto& conv0 = get("movement_encoder.main.0.weight", 3);  // [hid, in, 4]
  const auto& conv3 = get("movement_encoder.main.3.weight", 3);  // [latent, hid, 4]
  const auto& pos = get("text_encoder.pos_emb.weight", 2);       // [word, pos]
  const auto& tin = get("text_encoder.input_emb.weight", 2);     // [text_hidden, word]
  const auto& tout = get("text_encoder.output_net.3.weight", 2);  // [coemb, text_hidden]
  const auto& min = get("motion_encoder.input_emb.weight", 2);    // [motion_hidden, latent]
  c.dim_pose = conv0.size(1) + 4;
  c.dim_movement_enc_hidden = conv0.size(0);
  c.dim_movement_latent = conv3.size(0);
  c.dim_word = pos.size(0);
  c.dim_pos_ohot = pos.size(1);
  c.dim_text_hidden = tin.size(0);
  c.dim_coemb_hidden = tout.size(0);
  c.dim_motion_hidden = min.size(0);
  c.validate();
  return c;
}

MovementConvEncoderImpl::MovementConvEncoderImpl(int64_t input_size, int64_t hidden_size,
                                                 int64_t output_size) {
  main = register_module(
      "main",
      nn::Sequential(nn::Conv1d(nn::Conv1dOptions(input_size, hidden_size, 4).stride(2).padding(1)),
                     nn::Dropout(0.2), nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2)),
                     nn::Conv1d(nn::Conv1dOptions(hidden_size, output_size, 4).stride(2).padding(1)),
                     nn::Dropout(0.2), nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2))));
  out_net = register_module("out_net", nn::Linear(output_size, output_size));
}

torch::Tensor MovementConvEncoderImpl::forward(const torch::Tensor& inputs) {
  auto x = main->forward(inputs.permute({0, 2, 1})).permute({0, 2, 1});  // [B, T/4, out]
  return out_net->forward(x);
}

MotionEncoderBiGRUCoImpl::MotionEncoderBiGRUCoImpl(int64_t input_size, int64_t hidden_size,
                                                   int64_t output_size) {
  input_emb = register_module("input_emb", nn::Linear(input_size, hidden_size));
  gru = register_module(
      "gru", nn::GRU(nn::GRUOptions(hidden_size, hidden_size).batch_first(true).bidirectional(true)));
  output_net = register_module("output_net", co_head(hidden_size, output_size));
  hidden = register_parameter("hidden", torch::randn({2, 1, hidden_size}));
}

torch::Tensor MotionEncoderBiGRUCoImpl::forward(const torch::Tensor& inputs,
                                                const torch::Tensor& lengths) {
  if (inputs.dim() != 3 || inputs.size(2) != input_emb->options.in_features())
    throw Error(fmt::format("motion encoder: expected inputs [B, T, {}], got {}",
                            input_emb->options.in_features(), shape_of(inputs)));
  auto l = check_lengths(lengths, inputs.size(0), inputs.size(1), "motion encoder");
  auto x = input_emb->forward(inputs);
  return output_net->forward(bigru_last(gru, hidden, x, l));
}

TextEncoderBiGRUCoImpl::TextEncoderBiGRUCoImpl(int64_t word_size, int64_t pos_size,
                                               int64_t hidden_size, int64_t output_size) {
  pos_emb = register_module("pos_emb", nn::Linear(pos_size, word_size));
  input_emb = register_module("input_emb", nn::Linear(word_size, hidden_size));
  gru = register_module(
      "gru", nn::GRU(nn::GRUOptions(hidden_size, hidden_size).batch_first(true).bidirectional(true)));
  output_net = register_module("output_net", co_head(hidden_size, output_size));
  hidden = register_parameter("hidden", torch::randn({2, 1, hidden_size}));
}

torch::Tensor TextEncoderBiGRUCoImpl::forward(const torch::Tensor& word_embs,
                                              const torch::Tensor& pos_ohot,
                                              const torch::Tensor& sent_lens) {
  const int64_t word = pos_emb->options.out_features(), pos = pos_emb->options.in_features();
  if (word_embs.dim() != 3 || word_embs.size(2) != word)
    throw Error(fmt::format("text encoder: expected word_embs [B, S, {}], got {}", word,
                            shape_of(word_embs)));
  if (pos_ohot.dim() != 3 || pos_ohot.size(0) != word_embs.size(0) ||
      pos_ohot.size(1) != word_embs.size(1) || pos_ohot.size(2) != pos)
    throw Error(fmt::format("text encoder: expected pos_ohot [{}, {}, {}], got {}",
                            word_embs.size(0), word_embs.size(1), pos, shape_of(pos_ohot)));
  auto l = check_lengths(sent_lens, word_embs.size(0), word_embs.size(1), "text encoder");
  auto x = input_emb->forward(word_embs + pos_emb->forward(pos_ohot));
  return output_net->forward(bigru_last(gru, hidden, x, l));
}

EvaluatorImpl::EvaluatorImpl(const EvaluatorConfig& cfg) : cfg_(cfg) {
  cfg_.validate();
  movement_encoder = register_module(
      "movement_encoder",
      MovementConvEncoder(cfg.dim_pose - 4, cfg.dim_movement_enc_hidden, cfg.dim_movement_latent));
  text_encoder = register_module(
      "text_encoder", TextEncoderBiGRUCo(cfg.dim_word, cfg.dim_pos_ohot, cfg.dim_text_hidden,
                                         cfg.dim_coemb_hidden));
  motion_encoder = register_module(
      "motion_encoder",
      MotionEncoderBiGRUCo(cfg.dim_movement_latent, cfg.dim_motion_hidden, cfg.dim_coemb_hidden));
}

torch::Tensor EvaluatorImpl::motion_embedding(const torch::Tensor& motions,
                                              const torch::Tensor& m_lens) {
  torch::NoGradGuard no_grad;
  ScopedBlasThreads one(1);  // the same embeddings for every BLAS thread count (motion-eval's ranks)
  if (motions.dim() != 3 || motions.size(2) != cfg_.dim_pose || motions.size(1) % cfg_.unit_length)
    throw Error(fmt::format(
        "evaluator: expected motions [B, T, {}] with T a multiple of {}, got {}", cfg_.dim_pose,
        cfg_.unit_length, shape_of(motions)));
  auto lens = check_lengths(m_lens, motions.size(0), motions.size(1), "evaluator motion lengths");
  auto tokens = torch::div(lens, cfg_.unit_length, "floor");
  if (tokens.min().item<int64_t>() < 1)
    throw Error(fmt::format("evaluator: motion lengths must be at least {} frames",
                            cfg_.unit_length));
  auto x = motions.to(torch::kFloat32).narrow(2, 0, cfg_.dim_pose - 4);  // drop foot contacts
  auto movements = movement_encoder->forward(x);
  return motion_encoder->forward(movements, tokens);
}

torch::Tensor EvaluatorImpl::text_embedding(const torch::Tensor& word_embs,
                                            const torch::Tensor& pos_ohot,
                                            const torch::Tensor& sent_lens) {
  torch::NoGradGuard no_grad;
  ScopedBlasThreads one(1);
  return text_encoder->forward(word_embs.to(torch::kFloat32), pos_ohot.to(torch::kFloat32),
                               sent_lens);
}

std::pair<torch::Tensor, torch::Tensor> EvaluatorImpl::co_embeddings(
    const torch::Tensor& word_embs, const torch::Tensor& pos_ohot, const torch::Tensor& sent_lens,
    const torch::Tensor& motions, const torch::Tensor& m_lens) {
  return {text_embedding(word_embs, pos_ohot, sent_lens), motion_embedding(motions, m_lens)};
}

StateDict read_evaluator_weights(const std::string& path) {
  try {
    if (!std::filesystem::exists(path)) throw Error("no such file");
    const auto ext = std::filesystem::path(path).extension().string();
    if (ext == ".safetensors") return read_safetensors(path).tensors;
    StateDict out;
    for (const char* key : {"movement_encoder", "text_encoder", "motion_encoder"}) {
      for (auto& [k, v] : read_torch_checkpoint(path, key)) out[std::string(key) + "." + k] = v;
    }
    return out;
  } catch (const std::exception& e) {
    throw Error(fmt::format("loading evaluator '{}': {}", path, e.what()));
  }
}

Evaluator load_evaluator(const std::string& path) {
  auto sd = read_evaluator_weights(path);
  sd.erase("word_vectors");
  try {
    Evaluator ev(EvaluatorConfig::from_state_dict(sd));
    load_into(*ev, sd, "evaluator");
    ev->eval();
    return ev;
  } catch (const std::exception& e) {
    throw Error(fmt::format("loading evaluator '{}': {}", path, e.what()));
  }
}

void save_evaluator(const std::string& path, Evaluator& evaluator,
                    const torch::Tensor& word_vectors, const std::vector<std::string>& vocab) {
  const auto& c = evaluator->config();
  std::map<std::string, std::string> meta = {
      {"format", "bipo-evaluator"},
      {"version", "1"},
      {"dim_pose", std::to_string(c.dim_pose)},
      {"dim_word", std::to_string(c.dim_word)},
      {"dim_pos_ohot", std::to_string(c.dim_pos_ohot)},
      {"dim_text_hidden", std::to_string(c.dim_text_hidden)},
      {"dim_coemb_hidden", std::to_string(c.dim_coemb_hidden)},
      {"dim_movement_enc_hidden", std::to_string(c.dim_movement_enc_hidden)},
      {"dim_movement_latent", std::to_string(c.dim_movement_latent)},
      {"dim_motion_hidden", std::to_string(c.dim_motion_hidden)},
      {"unit_length", std::to_string(c.unit_length)},
      {"max_text_len", std::to_string(c.max_text_len)},
      {"max_motion_length", std::to_string(c.max_motion_length)},
  };
  auto sd = module_state(*evaluator);
  if (word_vectors.defined()) {
    if (word_vectors.dim() != 2 || word_vectors.size(0) != static_cast<int64_t>(vocab.size()) ||
        word_vectors.size(1) != c.dim_word)
      throw Error(fmt::format("saving evaluator '{}': word vectors {} do not match {} words of {} dims",
                              path, shape_of(word_vectors), vocab.size(), c.dim_word));
    std::string joined;
    for (const auto& w : vocab) {
      if (w.find('\n') != std::string::npos)
        throw Error(fmt::format("saving evaluator '{}': a vocabulary word contains a newline", path));
      joined += (joined.empty() ? "" : "\n") + w;
    }
    meta["vocab"] = joined;
    sd["word_vectors"] = word_vectors.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  }
  write_safetensors(path, sd, meta);
}

std::optional<motion::WordVectors> read_evaluator_word_vectors(const std::string& path) {
  if (std::filesystem::path(path).extension() != ".safetensors") return std::nullopt;
  const auto nt = read_safetensors(path);
  auto it = nt.tensors.find("word_vectors");
  if (it == nt.tensors.end()) return std::nullopt;
  auto v = nt.metadata.find("version");
  if (v != nt.metadata.end() && v->second != "1")
    throw Error(fmt::format("'{}': Unsupported evaluator version {}.", path, v->second));
  auto voc = nt.metadata.find("vocab");
  if (voc == nt.metadata.end())
    throw Error(fmt::format("'{}': has word_vectors but no 'vocab' metadata", path));
  std::vector<std::string> words;
  size_t start = 0;
  while (true) {
    const size_t p = voc->second.find('\n', start);
    words.push_back(voc->second.substr(start, p == std::string::npos ? std::string::npos : p - start));
    if (p == std::string::npos) break;
    start = p + 1;
  }
  const auto t = it->second.to(torch::kFloat32).contiguous();
  if (t.dim() != 2 || t.size(0) != static_cast<int64_t>(words.size()))
    throw Error(fmt::format("'{}': word_vectors {} for {} vocabulary words", path, shape_of(t), words.size()));
  motion::FloatArray a({t.size(0), t.size(1)},
                       std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel()));
  try {
    return motion::WordVectors(std::move(a), words);
  } catch (const std::exception& e) {
    throw Error(fmt::format("'{}': {}", path, e.what()));
  }
}

}  // namespace bipo
