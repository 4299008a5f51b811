// libFuzzer target for the model configurations in our tokenizer and model files: the input is
// the `config` metadata string of a safetensors file. It goes to TransformerConfig::from_json
// (a BiPO model file, or the official/parity config.json) and, as a JSON object, to
// VQConfig::from_json of its "vq" member (a tokenizer file) and of itself (our form or the
// official parity form). Any input either reads or throws bipo::Error; a configuration that
// reads is valid, and writing it and reading it back gives the same configuration.
#include <cstddef>
#include <cstdint>
#include <string>

#include "bipo/error.h"
#include "bipo/model_config.h"

namespace {

bool same(const bipo::VQConfig& a, const bipo::VQConfig& b) {
  if (a.parts.size() != b.parts.size() || a.down_t != b.down_t || a.stride_t != b.stride_t ||
      a.depth != b.depth || a.dilation_growth_rate != b.dilation_growth_rate || a.mu != b.mu)
    return false;
  for (size_t i = 0; i < a.parts.size(); ++i) {
    const auto &p = a.parts[i], &q = b.parts[i];
    if (p.name != q.name || p.input_dim != q.input_dim || p.width != q.width || p.code_dim != q.code_dim ||
        p.n_codes != q.n_codes)
      return false;
  }
  return true;
}

void vq(const nlohmann::json& j) {
  bipo::VQConfig c;
  try {
    c = bipo::VQConfig::from_json(j);
  } catch (const bipo::Error&) {
    return;
  }
  c.validate();  // must not throw: from_json returns valid configurations only
  if (!same(c, bipo::VQConfig::from_json(nlohmann::json::parse(c.to_json().dump())))) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const auto c = bipo::TransformerConfig::from_json(text);
    c.validate();
    const auto d = bipo::TransformerConfig::from_json(c.to_json());
    if (d.to_json() != c.to_json()) __builtin_trap();
  } catch (const bipo::Error&) {
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);  // the tokenizer loader parses the string first, then .at("vq")
  } catch (const nlohmann::json::exception&) {
    return 0;
  }
  if (j.is_object() && j.contains("vq")) vq(j["vq"]);
  vq(j);
  return 0;
}
