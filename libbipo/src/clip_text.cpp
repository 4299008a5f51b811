#include "bipo/clip_text.h"

#include <torch/csrc/jit/ir/ir.h>

#include <cmath>
#include <set>

#include "bipo/error.h"

namespace bipo {
namespace {

std::string shape_str(const torch::IntArrayRef s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

const torch::Tensor& need(const StateDict& sd, const std::string& key, int64_t dims) {
  const auto it = sd.find(key);
  if (it == sd.end()) throw Error("CLIP text state_dict has no key '" + key + "'");
  if (it->second.dim() != dims)
    throw Error("CLIP text state_dict key '" + key + "': expected " + std::to_string(dims) +
                " dimensions, got shape " + shape_str(it->second.sizes()));
  return it->second;
}

// CLIP's LayerNorm subclass: compute in fp32, return in the input's dtype.
torch::Tensor layer_norm_fp32(torch::nn::LayerNorm& ln, const torch::Tensor& x) {
  return ln->forward(x.to(torch::kFloat)).to(x.scalar_type());
}

}  // namespace

void ClipTextConfig::validate() const {
  const auto pos = [](int64_t v, const char* name) {
    if (v <= 0)
      throw Error(std::string("CLIP text config: ") + name + " must be positive, got " +
                  std::to_string(v));
  };
  pos(width, "width");
  pos(layers, "layers");
  pos(heads, "heads");
  pos(vocab_size, "vocab_size");
  pos(context_length, "context_length");
  pos(embed_dim, "embed_dim");
  if (width % heads)
    throw Error("CLIP text config: width " + std::to_string(width) + " is not divisible by heads " +
                std::to_string(heads));
}

ClipTextConfig ClipTextConfig::from_state_dict(const StateDict& sd) {
  ClipTextConfig c;
  c.embed_dim = need(sd, "text_projection", 2).size(1);
  c.context_length = need(sd, "positional_embedding", 2).size(0);
  c.vocab_size = need(sd, "token_embedding.weight", 2).size(0);
  c.width = need(sd, "ln_final.weight", 1).size(0);
  c.heads = c.width / 64;
  std::set<std::string> blocks;
  const std::string prefix = "transformer.resblocks.";
  for (const auto& [k, v] : sd)
    if (k.compare(0, prefix.size(), prefix) == 0)
      blocks.insert(k.substr(prefix.size(), k.find('.', prefix.size()) - prefix.size()));
  c.layers = static_cast<int64_t>(blocks.size());
  if (c.layers == 0) throw Error("CLIP text state_dict has no 'transformer.resblocks.*' keys");
  c.validate();
  return c;
}

ClipAttentionImpl::ClipAttentionImpl(int64_t width, int64_t heads) : width_(width), heads_(heads) {
  in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * width, width}));
  in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * width}));
  out_proj = register_module("out_proj", torch::nn::Linear(width, width));
  torch::nn::init::xavier_uniform_(in_proj_weight);
}

torch::Tensor ClipAttentionImpl::forward(const torch::Tensor& x, const torch::Tensor& mask) {
  // The operation order of torch 1.13's F.multi_head_attention_forward, for fp16 parity.
  const int64_t b = x.size(0), l = x.size(1), d = width_ / heads_;
  const auto qkv = torch::nn::functional::linear(x, in_proj_weight, in_proj_bias).chunk(3, -1);
  const auto heads = [&](const torch::Tensor& t) {  // [B, L, W] -> [B*H, L, D]
    return t.reshape({b, l, heads_, d}).permute({0, 2, 1, 3}).reshape({b * heads_, l, d});
  };
  const auto q = heads(qkv[0]) / std::sqrt(static_cast<double>(d));
  const auto k = heads(qkv[1]);
  const auto v = heads(qkv[2]);
  auto attn = torch::baddbmm(mask, q, k.transpose(-2, -1)).softmax(-1);  // [B*H, L, L]
  auto out =
      torch::bmm(attn, v).reshape({b, heads_, l, d}).permute({0, 2, 1, 3}).reshape({b, l, width_});
  return out_proj->forward(out);
}

ClipMlpImpl::ClipMlpImpl(int64_t width) {
  c_fc = register_module("c_fc", torch::nn::Linear(width, 4 * width));
  c_proj = register_module("c_proj", torch::nn::Linear(4 * width, width));
}

torch::Tensor ClipMlpImpl::forward(const torch::Tensor& x) {
  auto h = c_fc->forward(x);
  h = h * torch::sigmoid(1.702 * h);  // QuickGELU
  return c_proj->forward(h);
}

ClipResidualBlockImpl::ClipResidualBlockImpl(int64_t width, int64_t heads) {
  ln_1 =
      register_module("ln_1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width}).eps(1e-5)));
  attn = register_module("attn", ClipAttention(width, heads));
  ln_2 =
      register_module("ln_2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({width}).eps(1e-5)));
  mlp = register_module("mlp", ClipMlp(width));
}

torch::Tensor ClipResidualBlockImpl::forward(const torch::Tensor& x, const torch::Tensor& mask) {
  auto h = x + attn->forward(layer_norm_fp32(ln_1, x), mask);
  return h + mlp->forward(layer_norm_fp32(ln_2, h));
}

ClipTransformerImpl::ClipTransformerImpl(int64_t width, int64_t layers, int64_t heads) {
  resblocks = register_module("resblocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < layers; ++i) resblocks->push_back(ClipResidualBlock(width, heads));
}

ClipTextTowerImpl::ClipTextTowerImpl(const ClipTextConfig& config) : config_(config) {
  config_.validate();
  const auto& c = config_;
  token_embedding = register_module("token_embedding", torch::nn::Embedding(c.vocab_size, c.width));
  positional_embedding =
      register_parameter("positional_embedding", torch::randn({c.context_length, c.width}) * 0.01);
  transformer = register_module("transformer", ClipTransformer(c.width, c.layers, c.heads));
  ln_final = register_module(
      "ln_final", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c.width}).eps(1e-5)));
  text_projection =
      register_parameter("text_projection", torch::randn({c.width, c.embed_dim}) /
                                                std::sqrt(static_cast<double>(c.width)));
  // Not a registered buffer: CLIP's state_dict has no mask.
  mask_ = torch::full({c.context_length, c.context_length}, -std::numeric_limits<float>::infinity())
              .triu_(1);
}

torch::ScalarType ClipTextTowerImpl::compute_dtype() const { return text_projection.scalar_type(); }

void ClipTextTowerImpl::convert_to_half() {
  torch::NoGradGuard ng;
  const auto half = [](torch::Tensor& t) { t.set_data(t.data().to(torch::kHalf)); };
  half(text_projection);
  for (const auto& m : transformer->resblocks->children()) {
    auto block = std::dynamic_pointer_cast<ClipResidualBlockImpl>(m);
    half(block->attn->in_proj_weight);
    half(block->attn->in_proj_bias);
    half(block->attn->out_proj->weight);
    half(block->attn->out_proj->bias);
    half(block->mlp->c_fc->weight);
    half(block->mlp->c_fc->bias);
    half(block->mlp->c_proj->weight);
    half(block->mlp->c_proj->bias);
  }
}

torch::Tensor ClipTextTowerImpl::forward(const torch::Tensor& tokens) {
  return encode(tokens, nullptr);
}

torch::Tensor ClipTextTowerImpl::encode(const torch::Tensor& tokens,
                                        std::vector<torch::Tensor>* intermediates) {
  if (tokens.dim() != 2 || tokens.size(1) != config_.context_length)
    throw Error("CLIP text tower: tokens must be [B, " + std::to_string(config_.context_length) +
                "], got " + shape_str(tokens.sizes()));
  if (tokens.scalar_type() != torch::kLong && tokens.scalar_type() != torch::kInt)
    throw Error("CLIP text tower: tokens must be int64 or int32");
  const auto ids = tokens.to(text_projection.device(), torch::kLong);
  if (ids.numel() &&
      (ids.min().item<int64_t>() < 0 || ids.max().item<int64_t>() >= config_.vocab_size))
    throw Error("CLIP text tower: token ids must lie in [0, " + std::to_string(config_.vocab_size) +
                "), got [" + std::to_string(ids.min().item<int64_t>()) + ", " +
                std::to_string(ids.max().item<int64_t>()) + "]");
  const auto dtype = compute_dtype();
  const auto keep = [&](const torch::Tensor& x) {
    if (intermediates) intermediates->push_back(x.to(torch::kFloat).cpu());
  };
  auto x = token_embedding->forward(ids).to(dtype) + positional_embedding.to(dtype);  // [B, L, W]
  keep(x);
  const auto mask = mask_.to(x.device(), dtype);
  for (const auto& m : transformer->resblocks->children()) {
    x = std::dynamic_pointer_cast<ClipResidualBlockImpl>(m)->forward(x, mask);
    keep(x);
  }
  x = layer_norm_fp32(ln_final, x);
  keep(x);
  const auto eot = ids.argmax(-1);                                            // [B]
  const auto rows = x.index({torch::arange(x.size(0), eot.options()), eot});  // [B, W]
  return rows.matmul(text_projection);                                        // [B, E]
}

StateDict clip_text_keys(const StateDict& sd) {
  StateDict out;
  for (const auto& [k, v] : sd) {
    const bool text = k.rfind("transformer.", 0) == 0 || k.rfind("token_embedding.", 0) == 0 ||
                      k.rfind("ln_final.", 0) == 0 || k == "positional_embedding" ||
                      k == "text_projection";
    if (text) out[k] = v;
  }
  return out;
}

ClipTextTower load_clip_text_tower(const std::string& path, const torch::Device& device) {
  try {
    auto sd = clip_text_keys(load_state_dict(path));
    const auto config = ClipTextConfig::from_state_dict(sd);
    ClipTextTower tower(config);
    load_into(*tower, sd, "CLIP text tower");
    tower->eval();
    tower->to(device);
    if (device.is_cuda()) tower->convert_to_half();
    return tower;
  } catch (const std::exception& e) {
    throw Error("loading CLIP text state_dict '" + path + "': " + e.what());
  }
}

namespace {

void patch_block(torch::jit::Block* block, const std::string& device, bool to_float) {
  using torch::jit::attr::value;
  for (torch::jit::Node* node : block->nodes()) {
    for (torch::jit::Block* sub : node->blocks()) patch_block(sub, device, to_float);
    if (node->kind() == torch::jit::prim::Constant && node->hasAttribute(value) &&
        node->kindOf(value) == torch::jit::AttributeKind::s &&
        node->output()->type()->kind() == c10::TypeKind::DeviceObjType &&
        node->s(value) != device) {
      node->s_(value, device);
    }
    if (to_float && node->kind() == torch::jit::aten::to) {
      const auto inputs = node->inputs();
      for (size_t i = 1; i <= 2 && i < inputs.size(); ++i) {
        torch::jit::Node* c = inputs[i]->node();
        if (c->kind() == torch::jit::prim::Constant && c->hasAttribute(value) &&
            c->kindOf(value) == torch::jit::AttributeKind::i && c->i(value) == 5 /* half */)
          c->i_(value, 6 /* float */);
      }
    }
  }
}

}  // namespace

ClipScriptedText::ClipScriptedText(const std::string& path, const torch::Device& device)
    : device_(device), path_(path) {
  try {
    module_ = torch::jit::load(path, device);
  } catch (const std::exception& e) {
    throw Error("loading TorchScript CLIP '" + path + "': " + e.what());
  }
  if (!module_.find_method("encode_text"))
    throw Error("TorchScript CLIP '" + path + "' has no method encode_text");
  module_.eval();
  const std::string dev = device.str();
  const bool to_float = !device.is_cuda();
  for (const auto& m : module_.modules())
    for (const auto& method : m.get_methods()) patch_block(method.graph()->block(), dev, to_float);
  if (to_float) module_.to(torch::kFloat);
  for (const auto& p : module_.named_parameters(true))
    if (p.name == "token_embedding.weight") vocab_size_ = p.value.size(0);
}

torch::Tensor ClipScriptedText::encode_tokens(const torch::Tensor& tokens) {
  if (tokens.dim() != 2)
    throw Error("TorchScript CLIP '" + path_ + "': tokens must be [B, L], got " +
                shape_str(tokens.sizes()));
  torch::NoGradGuard ng;
  auto out = module_.get_method("encode_text")({tokens.to(device_, torch::kLong)}).toTensor();
  return out.to(torch::kFloat).cpu();
}

}  // namespace bipo
