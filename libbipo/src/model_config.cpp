#include "bipo/model_config.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <limits>
#include <optional>
#include <set>
#include <utility>

#include "bipo/error.h"

namespace bipo {
namespace {

const std::vector<std::pair<std::string, int>> kT2MParts = {
    {"Root", 7}, {"R_Leg", 50}, {"L_Leg", 50}, {"Backbone", 60}, {"R_Arm", 60}, {"L_Arm", 60}};


// An integer field: a JSON integer within T's range. (nlohmann's get<int>() converts a float
// such as 1e300 with a cast whose result is undefined, and wraps 2^32 + 4 to 4; found by
// fuzz_model_config.)
template <typename T>
T as_int(const nlohmann::json& v, const std::string& field) {
  if (v.is_number_unsigned()) {
    const uint64_t u = v.get<uint64_t>();
    if (u <= static_cast<uint64_t>(std::numeric_limits<T>::max())) return static_cast<T>(u);
  } else if (v.is_number_integer()) {
    const int64_t x = v.get<int64_t>();
    if (x >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
        x <= static_cast<int64_t>(std::numeric_limits<T>::max()))
      return static_cast<T>(x);
  } else {
    throw Error(fmt::format("{} must be an integer, got {}", field, v.dump()));
  }
  throw Error(fmt::format("{} = {} is out of range", field, v.dump()));
}

}  // namespace

const std::array<std::string, kNumParts>& part_names() {
  static const std::array<std::string, kNumParts> names = {"Root",     "R_Leg", "L_Leg",
                                                           "Backbone", "R_Arm", "L_Arm"};
  return names;
}

int part_index(const std::string& name) {
  const auto& n = part_names();
  for (int p = 0; p < kNumParts; ++p)
    if (n[p] == name) return p;
  throw Error(fmt::format("unknown body part '{}' (expected one of {})", name, fmt::join(n, ", ")));
}

// ---------------------------------------------------------------------------------------------
// VQ config

VQConfig VQConfig::paper() { return uniform(64, 128, 512); }

VQConfig VQConfig::uniform(int root_width, int width, int n_codes) {
  VQConfig c;
  for (const auto& [name, dim] : kT2MParts) {
    const int w = name == "Root" ? root_width : width;
    c.parts.push_back({name, dim, w, w, n_codes});
  }
  return c;
}

int VQConfig::total_input_dim() const {
  int n = 0;
  for (const auto& p : parts) n += p.input_dim;
  return n;
}

int VQConfig::receptive_field() const {
  // The encoder (vqvae.cpp): conv k3; per stage a conv k = 2 * stride, stride `stride_t`, then
  // `depth` dilated k3 convolutions; a last conv k3. Each layer of kernel k and dilation d adds
  // (k - 1) * d * (the input frames between two of its inputs).
  int rf = 1, jump = 1;
  rf += 2 * jump;
  for (int i = 0; i < down_t; ++i) {
    rf += (2 * stride_t - 1) * jump;
    jump *= stride_t;
    for (int j = 0, d = 1; j < depth; ++j, d *= dilation_growth_rate) rf += 2 * d * jump;
  }
  return rf + 2 * jump;
}

void VQConfig::validate() const {
  auto bad = [](const std::string& field, const std::string& value, const char* rule) {
    throw Error(fmt::format("VQ config: {} = {}: {}", field, value, rule));
  };
  if (parts.empty()) bad("parts", "[]", "needs at least one part");
  for (size_t i = 0; i < parts.size(); ++i) {
    const auto& p = parts[i];
    const std::string at = fmt::format("parts[{}] ('{}')", i, p.name);
    if (p.name.empty()) bad(at + ".name", "\"\"", "must not be empty");
    for (size_t j = 0; j < i; ++j)
      if (parts[j].name == p.name) bad(at + ".name", p.name, "is used twice");
    if (p.input_dim < 1) bad(at + ".input_dim", std::to_string(p.input_dim), "must be >= 1");
    if (p.width < 1) bad(at + ".width", std::to_string(p.width), "must be >= 1");
    if (p.code_dim < 1) bad(at + ".code_dim", std::to_string(p.code_dim), "must be >= 1");
    if (p.n_codes < 2 || p.n_codes > 65536)
      bad(at + ".n_codes", std::to_string(p.n_codes), "must be in 2..65536");
  }
  if (down_t < 0 || down_t > 8) bad("down_t", std::to_string(down_t), "must be in 0..8");
  if (stride_t != 2)
    bad("stride_t", std::to_string(stride_t), "must be 2 (the decoder up-samples by 2)");
  if (depth < 1 || depth > 16) bad("depth", std::to_string(depth), "must be in 1..16");
  if (dilation_growth_rate < 1 || dilation_growth_rate > 16)
    bad("dilation_growth_rate", std::to_string(dilation_growth_rate), "must be in 1..16");
  if (!(mu > 0.0 && mu < 1.0)) bad("mu", fmt::format("{}", mu), "must be in (0, 1)");
}

nlohmann::json VQConfig::to_json() const {
  nlohmann::json j;
  j["parts"] = nlohmann::json::array();
  for (const auto& p : parts)
    j["parts"].push_back({{"name", p.name},
                          {"input_dim", p.input_dim},
                          {"width", p.width},
                          {"code_dim", p.code_dim},
                          {"n_codes", p.n_codes}});
  j["down_t"] = down_t;
  j["stride_t"] = stride_t;
  j["depth"] = depth;
  j["dilation_growth_rate"] = dilation_growth_rate;
  j["mu"] = mu;
  return j;
}

VQConfig VQConfig::from_json(const nlohmann::json& j) {
  VQConfig c;
  try {
    if (!j.is_object()) throw Error("expected a JSON object");
    if (j.contains("parts")) {
      for (const auto& p : j.at("parts"))
        c.parts.push_back({p.at("name").get<std::string>(), as_int<int>(p.at("input_dim"), "input_dim"),
                           as_int<int>(p.at("width"), "width"), as_int<int>(p.at("code_dim"), "code_dim"),
                           as_int<int>(p.at("n_codes"), "n_codes")});
    } else {
      // The official option names, as in the parity config.json.
      const auto& in = j.at("parts_input_dim");
      for (const auto& [name, dim] : kT2MParts) {
        PartVQConfig p;
        p.name = name;
        p.input_dim = in.contains(name) ? as_int<int>(in.at(name), "parts_input_dim." + name) : dim;
        p.width = as_int<int>(j.at("parts_hidden_dim").at(name), "parts_hidden_dim." + name);
        p.code_dim = as_int<int>(j.at("parts_code_dim").at(name), "parts_code_dim." + name);
        if (j.contains("parts_output_dim") && as_int<int>(j["parts_output_dim"].at(name), "parts_output_dim." + name) != p.code_dim)
          throw Error(fmt::format("parts_output_dim['{}'] must equal parts_code_dim", name));
        p.n_codes = as_int<int>(j.at("parts_code_nb").at(name), "parts_code_nb." + name);
        c.parts.push_back(p);
      }
      if (j.contains("activation") && j["activation"] != "relu")
        throw Error(fmt::format("activation {} is not supported (only relu)", j["activation"].dump()));
      if (j.contains("norm") && !j["norm"].is_null())
        throw Error(fmt::format("norm {} is not supported (only null)", j["norm"].dump()));
      if (j.contains("quantizer") && j["quantizer"] != "ema_reset")
        throw Error(fmt::format("quantizer {} is not supported (only ema_reset)", j["quantizer"].dump()));
    }
    if (j.contains("down_t")) c.down_t = as_int<int>(j["down_t"], "down_t");
    if (j.contains("stride_t")) c.stride_t = as_int<int>(j["stride_t"], "stride_t");
    if (j.contains("depth")) c.depth = as_int<int>(j["depth"], "depth");
    if (j.contains("dilation_growth_rate")) c.dilation_growth_rate = as_int<int>(j["dilation_growth_rate"], "dilation_growth_rate");
    if (j.contains("mu")) c.mu = j["mu"].get<double>();
  } catch (const Error& e) {
    throw Error(std::string("VQ config: ") + e.what());
  } catch (const std::exception& e) {
    throw Error(std::string("VQ config: bad or missing field: ") + e.what());
  }
  c.validate();
  return c;
}

// ---------------------------------------------------------------------------------------------
// Config

void TransformerConfig::validate() const {
  auto positive = [](const char* name, int64_t v) {
    if (v <= 0) throw Error(fmt::format("transformer config: {} must be positive, got {}", name, v));
  };
  positive("clip_dim", clip_dim);
  positive("num_layers", num_layers);
  positive("n_head", n_head);
  positive("embed_dim", embed_dim);
  positive("fc_rate", fc_rate);
  if (block_size < 3 || block_size % 2 == 0)
    throw Error(fmt::format("transformer config: block_size must be odd and >= 3, got {}", block_size));
  if (embed_dim % 8 != 0)
    throw Error(fmt::format("transformer config: embed_dim must be a multiple of 8, got {}", embed_dim));
  if (embed_dim % n_head != 0)
    throw Error(fmt::format("transformer config: embed_dim {} is not a multiple of n_head {}",
                            embed_dim, n_head));
  if (num_mlp_layers < 2)
    throw Error(fmt::format("transformer config: num_mlp_layers must be >= 2, got {}", num_mlp_layers));
  if (!(dropout >= 0.0 && dropout < 1.0))
    throw Error(fmt::format("transformer config: dropout must be in [0, 1), got {}", dropout));
  if (!std::isfinite(alpha))
    throw Error(fmt::format("transformer config: alpha must be finite, got {}", alpha));
}

TransformerConfig TransformerConfig::from_json(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& e) {
    throw Error(fmt::format("transformer config: invalid JSON: {}", e.what()));
  }
  if (j.contains("trans") && j["trans"].is_object()) j = j["trans"];  // the parity config.json
  TransformerConfig c;
  auto get_i = [&](const char* k, int64_t& dst) {
    if (j.contains(k)) dst = as_int<int64_t>(j[k], std::string("transformer config: ") + k);
  };
  try {
    get_i("clip_dim", c.clip_dim);
    get_i("block_size", c.block_size);
    get_i("num_layers", c.num_layers);
    get_i("n_head", c.n_head);
    get_i("fc_rate", c.fc_rate);
    get_i("num_mlp_layers", c.num_mlp_layers);
    get_i("embed_dim", c.embed_dim);
    if (j.contains("drop_out_rate")) c.dropout = j["drop_out_rate"].get<double>();
    if (j.contains("alpha")) c.alpha = j["alpha"].get<double>();
    if (j.contains("use_fuse")) c.use_fuse = j["use_fuse"].get<bool>();
    if (j.contains("fuse_ver") && j["fuse_ver"].get<std::string>() != "V1_3")
      throw Error(fmt::format("transformer config: fuse_ver '{}' is not supported (only V1_3)",
                              j["fuse_ver"].get<std::string>()));
    auto uniform = [&](const char* k) -> std::optional<int64_t> {
      if (!j.contains(k)) return std::nullopt;
      std::set<int64_t> vals;
      for (const auto& name : part_names()) {
        if (!j[k].contains(name))
          throw Error(fmt::format("transformer config: {} has no entry for part '{}'", k, name));
        vals.insert(as_int<int64_t>(j[k][name], fmt::format("transformer config: {}.{}", k, name)));
      }
      if (vals.size() != 1)
        throw Error(fmt::format("transformer config: {} differs between parts ({}); only equal "
                                "sizes are supported", k, fmt::join(vals, ", ")));
      return *vals.begin();
    };
    if (auto d = uniform("parts_embed_dim")) c.embed_dim = *d;
    if (auto nb = uniform("parts_code_nb"); nb && *nb != kNumCodes)
      throw Error(fmt::format("transformer config: parts_code_nb must be {} (the END/PAD/MASK ids "
                              "are literals in the model), got {}", kNumCodes, *nb));
  } catch (const nlohmann::json::exception& e) {
    throw Error(fmt::format("transformer config: bad value: {}", e.what()));
  }
  c.validate();
  return c;
}

std::string TransformerConfig::to_json() const {
  nlohmann::json j;
  j["clip_dim"] = clip_dim;
  j["block_size"] = block_size;
  j["num_layers"] = num_layers;
  j["n_head"] = n_head;
  j["drop_out_rate"] = dropout;
  j["fc_rate"] = fc_rate;
  j["use_fuse"] = use_fuse;
  j["fuse_ver"] = "V1_3";
  j["alpha"] = alpha;
  j["num_mlp_layers"] = num_mlp_layers;
  for (const auto& name : part_names()) {
    j["parts_embed_dim"][name] = embed_dim;
    j["parts_code_nb"][name] = kNumCodes;
  }
  return j.dump();
}

}  // namespace bipo
