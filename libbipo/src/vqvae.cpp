#include "bipo/vqvae.h"

#include <fmt/format.h>

#include "bipo/error.h"

namespace bipo {
namespace {

namespace nn = torch::nn;

nn::Conv1d conv(int in, int out, int k, int stride, int pad, int dil = 1) {
  return nn::Conv1d(nn::Conv1dOptions(in, out, k).stride(stride).padding(pad).dilation(dil));
}

std::string shape_of(const torch::Tensor& t) {
  return fmt::format("[{}]", fmt::join(t.sizes(), ", "));
}

}  // namespace

ResConv1DBlockImpl::ResConv1DBlockImpl(int width, int dilation) {
  conv1_ = register_module("conv1", conv(width, width, 3, 1, dilation, dilation));
  conv2_ = register_module("conv2", conv(width, width, 1, 1, 0));
}

torch::Tensor ResConv1DBlockImpl::forward(const torch::Tensor& x) {
  return x + conv2_(torch::relu(conv1_(torch::relu(x))));
}

Resnet1DImpl::Resnet1DImpl(int width, int depth, int growth) {
  model_ = nn::Sequential();
  int dil = 1;
  for (int d = 1; d < depth; ++d) dil *= growth;
  for (int d = depth - 1; d >= 0; --d) {  // reversed: largest dilation first
    model_->push_back(ResConv1DBlock(width, dil));
    dil /= growth == 0 ? 1 : growth;
  }
  model_ = register_module("model", model_);
}

// The official nn.Sequential(conv, Resnet1D) of each encoder stage ("model.2.0", "model.2.1").
class DownBlockImpl : public nn::Module {
 public:
  DownBlockImpl(nn::Conv1d c, Resnet1D r)
      : conv_(register_module("0", c)), res_(register_module("1", r)) {}
  torch::Tensor forward(const torch::Tensor& x) { return res_(conv_(x)); }

 private:
  nn::Conv1d conv_;
  Resnet1D res_;
};
TORCH_MODULE(DownBlock);

// nn.Sequential(Resnet1D, Upsample(x2, nearest), conv) of each decoder stage ("model.2.0",
// "model.2.2"; the upsample "model.2.1" holds no weights).
class UpBlockImpl : public nn::Module {
 public:
  UpBlockImpl(Resnet1D r, nn::Conv1d c)
      : res_(register_module("0", r)), conv_(register_module("2", c)) {}
  torch::Tensor forward(const torch::Tensor& x) {
    static const double kScale[] = {2.0};
    return conv_(torch::upsample_nearest1d(res_(x), c10::nullopt, at::ArrayRef<double>(kScale)));
  }

 private:
  Resnet1D res_;
  nn::Conv1d conv_;
};
TORCH_MODULE(UpBlock);

EncoderImpl::EncoderImpl(const PartVQConfig& p, const VQConfig& cfg) {
  const int w = p.width, k = cfg.stride_t * 2, pad = cfg.stride_t / 2;
  model_ = nn::Sequential();
  model_->push_back(conv(p.input_dim, w, 3, 1, 1));
  model_->push_back(nn::ReLU());
  for (int i = 0; i < cfg.down_t; ++i)
    model_->push_back(DownBlock(conv(w, w, k, cfg.stride_t, pad),
                                Resnet1D(w, cfg.depth, cfg.dilation_growth_rate)));
  model_->push_back(conv(w, p.code_dim, 3, 1, 1));
  model_ = register_module("model", model_);
}

DecoderImpl::DecoderImpl(const PartVQConfig& p, const VQConfig& cfg) {
  const int w = p.width;
  model_ = nn::Sequential();
  model_->push_back(conv(p.code_dim, w, 3, 1, 1));
  model_->push_back(nn::ReLU());
  for (int i = 0; i < cfg.down_t; ++i)
    model_->push_back(UpBlock(Resnet1D(w, cfg.depth, cfg.dilation_growth_rate), conv(w, w, 3, 1, 1)));
  model_->push_back(conv(w, w, 3, 1, 1));
  model_->push_back(nn::ReLU());
  model_->push_back(conv(w, p.input_dim, 3, 1, 1));
  model_ = register_module("model", model_);
}

QuantizerImpl::QuantizerImpl(int n_codes, int code_dim, double mu)
    : n_codes_(n_codes), code_dim_(code_dim), mu_(mu) {
  codebook_ = register_buffer("codebook", torch::zeros({n_codes, code_dim}));
}

torch::Tensor QuantizerImpl::quantize(const torch::Tensor& x) const {
  if (x.dim() != 2 || x.size(1) != code_dim_)
    throw Error(fmt::format("quantize: expected [N, {}], got {}", code_dim_, shape_of(x)));
  // The official expression, term by term, so ties and rounding agree.
  const auto k_w = codebook_.t();
  const auto dist = torch::sum(x * x, -1, true) - 2 * torch::matmul(x, k_w) +
                    torch::sum(k_w * k_w, 0, true);  // [N, K]
  return std::get<1>(torch::min(dist, -1));
}

torch::Tensor QuantizerImpl::dequantize(const torch::Tensor& idx) const {
  return torch::embedding(codebook_, idx);
}

torch::Tensor QuantizerImpl::tile(const torch::Tensor& x, torch::Generator* rng) const {
  const int64_t n = x.size(0);
  if (n >= n_codes_) return x;
  const int64_t reps = (n_codes_ + n - 1) / n;
  auto out = x.repeat({reps, 1});
  const double std = 0.01 / std::sqrt(static_cast<double>(code_dim_));
  // A CPU generator (seeded, saved for resume) drives the noise whatever the device.
  auto noise = rng ? torch::randn(out.sizes(), *rng, out.options().device(torch::kCPU)).to(out.device())
                   : torch::randn(out.sizes(), out.options());
  return out + noise * std;
}

void QuantizerImpl::init_codebook(const torch::Tensor& x, torch::Generator* rng) {
  torch::NoGradGuard ng;
  const auto out = tile(x, rng);
  codebook_.copy_(out.slice(0, 0, n_codes_));
  code_sum_ = codebook_.clone();
  code_count_ = torch::ones({n_codes_}, codebook_.options());
  initialized_ = true;
}

torch::Tensor QuantizerImpl::update_codebook(const torch::Tensor& x, const torch::Tensor& idx,
                                             torch::Generator* rng) {
  torch::NoGradGuard ng;
  auto onehot = torch::zeros({n_codes_, x.size(0)}, x.options());
  onehot.scatter_(0, idx.view({1, x.size(0)}), 1);
  const auto sum = torch::matmul(onehot, x);  // [K, C]
  const auto count = onehot.sum(-1);          // [K]
  const auto rand = tile(x, rng).slice(0, 0, n_codes_);
  code_sum_ = mu_ * code_sum_ + (1.0 - mu_) * sum;
  code_count_ = mu_ * code_count_ + (1.0 - mu_) * count;
  const auto usage = (code_count_.view({n_codes_, 1}) >= 1.0).to(x.scalar_type());
  const auto update = code_sum_.view({n_codes_, code_dim_}) / code_count_.view({n_codes_, 1});
  codebook_.copy_(usage * update + (1 - usage) * rand);
  const auto prob = count / count.sum();
  return torch::exp(-torch::sum(prob * torch::log(prob + 1e-7)));
}

QuantizerImpl::Output QuantizerImpl::forward(const torch::Tensor& x, torch::Generator* rng) {
  if (x.dim() != 3 || x.size(1) != code_dim_)
    throw Error(fmt::format("quantizer: expected [B, {}, L], got {}", code_dim_, shape_of(x)));
  const int64_t n = x.size(0), l = x.size(2);
  const auto flat = x.permute({0, 2, 1}).contiguous().view({-1, code_dim_});  // [B*L, C]
  // Every rank's latents in rank order (data-parallel training), else this batch's.
  const auto all = is_training() && gather_ ? gather_(flat.detach()) : flat.detach();
  if (is_training() && !initialized_) init_codebook(all, rng);
  Output out;
  {
    torch::NoGradGuard ng;
    out.indices = quantize(flat);
  }
  const auto xd = dequantize(out.indices).detach();  // looked up before the update, as upstream
  if (is_training()) {
    torch::Tensor all_idx = out.indices;
    if (gather_) {
      torch::NoGradGuard ng;
      all_idx = quantize(all);
    }
    out.perplexity = update_codebook(all, all_idx, rng);
  } else {
    torch::NoGradGuard ng;
    const auto count = torch::bincount(out.indices, {}, n_codes_).to(x.scalar_type());
    const auto prob = count / count.sum();
    out.perplexity = torch::exp(-torch::sum(prob * torch::log(prob + 1e-7)));
  }
  out.commit = torch::mse_loss(flat, xd);
  const auto st = flat + (xd - flat).detach();
  out.quantized = st.view({n, l, -1}).permute({0, 2, 1}).contiguous();
  return out;
}

std::vector<std::pair<std::string, torch::Tensor>> QuantizerImpl::ema_state() const {
  return {{"code_sum", initialized_ ? code_sum_ : torch::empty({0})},
          {"code_count", initialized_ ? code_count_ : torch::empty({0})},
          {"initialized", torch::tensor(initialized_ ? 1 : 0, torch::kInt64)}};
}

void QuantizerImpl::set_ema_state(const std::vector<std::pair<std::string, torch::Tensor>>& s) {
  torch::Tensor sum, count, init;
  for (const auto& [k, v] : s) {
    if (k == "code_sum") sum = v;
    else if (k == "code_count") count = v;
    else if (k == "initialized") init = v;
  }
  if (!init.defined() || !sum.defined() || !count.defined())
    throw Error("quantizer EMA state needs code_sum, code_count and initialized");
  initialized_ = init.item<int64_t>() != 0;
  if (!initialized_) {
    code_sum_ = torch::Tensor();
    code_count_ = torch::Tensor();
    return;
  }
  if (sum.sizes() != codebook_.sizes() || count.dim() != 1 || count.size(0) != n_codes_)
    throw Error(fmt::format("quantizer EMA state: expected code_sum [{}, {}] and code_count [{}], "
                            "got {} and {}",
                            n_codes_, code_dim_, n_codes_, shape_of(sum), shape_of(count)));
  code_sum_ = sum.to(codebook_.options()).clone();
  code_count_ = count.to(codebook_.options()).clone();
}

VQVAEBodyPartImpl::VQVAEBodyPartImpl(const VQConfig& cfg) {
  for (const auto& p : cfg.parts) {
    enc.push_back(register_module("enc_" + p.name, Encoder(p, cfg)));
    dec.push_back(register_module("dec_" + p.name, Decoder(p, cfg)));
    quant.push_back(register_module("quantizer_" + p.name, Quantizer(p.n_codes, p.code_dim, cfg.mu)));
  }
}

PartVQVAEImpl::PartVQVAEImpl(VQConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  vqvae = register_module("vqvae", VQVAEBodyPart(cfg_));
}

void PartVQVAEImpl::check_parts(const std::vector<torch::Tensor>& parts, const char* what) const {
  if (static_cast<int>(parts.size()) != cfg_.n_parts())
    throw Error(fmt::format("{}: expected {} parts, got {}", what, cfg_.n_parts(), parts.size()));
  for (int p = 0; p < cfg_.n_parts(); ++p) {
    const auto& x = parts[p];
    const auto& pc = cfg_.parts[p];
    if (x.dim() != 3 || x.size(2) != pc.input_dim || x.size(1) % cfg_.frames_per_token() != 0 ||
        x.size(1) == 0 || x.size(0) != parts[0].size(0) || x.size(1) != parts[0].size(1))
      throw Error(fmt::format("{}: part {} ('{}'): expected [B, T, {}] with T a positive multiple "
                              "of {} (B, T as part 0), got {}",
                              what, p, pc.name, pc.input_dim, cfg_.frames_per_token(), shape_of(x)));
  }
}

std::vector<torch::Tensor> PartVQVAEImpl::encode_latent(const std::vector<torch::Tensor>& parts) {
  check_parts(parts, "encode");
  std::vector<torch::Tensor> out;
  for (int p = 0; p < cfg_.n_parts(); ++p)
    out.push_back(vqvae->enc[p]->forward(parts[p].permute({0, 2, 1}).to(torch::kFloat32)));
  return out;
}

std::vector<torch::Tensor> PartVQVAEImpl::encode(const std::vector<torch::Tensor>& parts) {
  const auto lat = encode_latent(parts);
  std::vector<torch::Tensor> out;
  for (int p = 0; p < cfg_.n_parts(); ++p) {
    const auto& z = lat[p];  // [B, C, L]
    const auto flat = z.permute({0, 2, 1}).contiguous().view({-1, z.size(1)});
    out.push_back(vqvae->quant[p]->quantize(flat).view({z.size(0), -1}));
  }
  return out;
}

std::vector<torch::Tensor> PartVQVAEImpl::decode(const std::vector<torch::Tensor>& indices) {
  if (static_cast<int>(indices.size()) != cfg_.n_parts())
    throw Error(fmt::format("decode: expected {} index sequences, got {}", cfg_.n_parts(),
                            indices.size()));
  std::vector<torch::Tensor> out;
  for (int p = 0; p < cfg_.n_parts(); ++p) {
    const auto& idx = indices[p];
    const auto& pc = cfg_.parts[p];
    if (idx.dim() != 2 || idx.size(1) == 0 || idx.sizes() != indices[0].sizes() ||
        idx.scalar_type() != torch::kInt64)
      throw Error(fmt::format("decode: part {} ('{}'): expected int64 [B, L] with L >= 1 as part 0 "
                              "{}, got {} {}",
                              p, pc.name, shape_of(indices[0]), c10::toString(idx.scalar_type()),
                              shape_of(idx)));
    const int64_t lo = idx.min().item<int64_t>(), hi = idx.max().item<int64_t>();
    if (lo < 0 || hi >= pc.n_codes)
      throw Error(fmt::format("decode: part '{}': code index {} out of range 0..{}", pc.name,
                              lo < 0 ? lo : hi, pc.n_codes - 1));
    const auto xd = vqvae->quant[p]->dequantize(idx).permute({0, 2, 1}).contiguous();  // [B, C, L]
    out.push_back(vqvae->dec[p]->forward(xd).permute({0, 2, 1}));
  }
  return out;
}

PartVQVAEImpl::TrainOutput PartVQVAEImpl::forward(const std::vector<torch::Tensor>& parts,
                                                  torch::Generator* rng, const std::vector<bool>& only) {
  check_parts(parts, "forward");
  if (!only.empty() && static_cast<int>(only.size()) != cfg_.n_parts())
    throw Error(fmt::format("forward: a selection of {} parts for a model of {}", only.size(), cfg_.n_parts()));
  TrainOutput out;
  for (int p = 0; p < cfg_.n_parts(); ++p) {
    if (!only.empty() && !only[p]) {
      for (auto* v : {&out.recon, &out.commit, &out.perplexity, &out.indices}) v->emplace_back();
      continue;
    }
    const auto z = vqvae->enc[p]->forward(parts[p].permute({0, 2, 1}).to(torch::kFloat32));
    auto q = vqvae->quant[p]->forward(z, rng);
    out.recon.push_back(vqvae->dec[p]->forward(q.quantized).permute({0, 2, 1}));
    out.commit.push_back(q.commit);
    out.perplexity.push_back(q.perplexity);
    out.indices.push_back(q.indices);
  }
  return out;
}

}  // namespace bipo
