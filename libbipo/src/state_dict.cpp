#include "bipo/state_dict.h"

#include <fmt/format.h>
#include <torch/script.h>
#include <torch/serialize.h>

#include <cstring>
#include <nlohmann/json.hpp>
#include <set>

#include "bipo/error.h"
#include "bipo/safetensors_header.h"
#include "motion/io/file.h"

namespace bipo {
namespace {

struct StDType {
  const char* name;
  torch::ScalarType type;
  int size;
};
constexpr StDType kStDTypes[] = {
    {"F32", torch::kFloat32, 4}, {"F64", torch::kFloat64, 8}, {"F16", torch::kFloat16, 2},
    {"BF16", torch::kBFloat16, 2}, {"I64", torch::kInt64, 8}, {"I32", torch::kInt32, 4},
    {"I16", torch::kInt16, 2}, {"I8", torch::kInt8, 1}, {"U8", torch::kUInt8, 1},
    {"BOOL", torch::kBool, 1},
};

const StDType& st_dtype(const std::string& name, const std::string& what) {
  for (const auto& d : kStDTypes)
    if (name == d.name) return d;
  throw Error(fmt::format("{}: unsupported safetensors dtype '{}'", what, name));
}

const StDType& st_dtype(torch::ScalarType t) {
  for (const auto& d : kStDTypes)
    if (t == d.type) return d;
  throw Error(fmt::format("safetensors: cannot store dtype {}", c10::toString(t)));
}

std::string sizes_str(at::IntArrayRef s) {
  std::string out = "[";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + "]";
}

}  // namespace

NamedTensors read_safetensors(const std::string& path) {
  const std::string what = fmt::format("'{}'", path);
  std::vector<uint8_t> bytes;
  try {
    bytes = motion::read_file(path);
  } catch (const std::exception& e) {
    throw Error(e.what());
  }
  SafetensorsHeader header = parse_safetensors_header(bytes.data(), bytes.size(), what);
  NamedTensors out;
  out.metadata = std::move(header.metadata);
  for (const auto& info : header.tensors) {
    const auto& dt = st_dtype(info.dtype, what);
    auto t = torch::empty(info.shape, torch::TensorOptions().dtype(dt.type));
    if (info.end > info.begin) std::memcpy(t.data_ptr(), bytes.data() + info.begin, info.end - info.begin);
    out.tensors[info.name] = t;
  }
  return out;
}

void write_safetensors(const std::string& path, const StateDict& tensors,
                       const std::map<std::string, std::string>& metadata) {
  nlohmann::json header = nlohmann::json::object();
  if (!metadata.empty()) header["__metadata__"] = metadata;
  uint64_t off = 0;
  std::vector<torch::Tensor> order;
  for (const auto& [name, t0] : tensors) {
    auto t = t0.detach().to(torch::kCPU).contiguous();
    const auto& dt = st_dtype(t.scalar_type());
    const uint64_t nb = static_cast<uint64_t>(t.numel()) * dt.size;
    header[name] = {{"dtype", dt.name}, {"shape", t.sizes().vec()}, {"data_offsets", {off, off + nb}}};
    off += nb;
    order.push_back(t);
  }
  std::string h = header.dump();
  while (h.size() % 8) h.push_back(' ');
  motion::AtomicFile f(path);
  const uint64_t n = h.size();
  f.stream().write(reinterpret_cast<const char*>(&n), 8);
  f.stream().write(h.data(), static_cast<std::streamsize>(h.size()));
  for (const auto& t : order)
    f.stream().write(static_cast<const char*>(t.data_ptr()),
                     static_cast<std::streamsize>(t.numel() * t.element_size()));
  f.commit();
}

// read_torch_checkpoint: implemented in torch_checkpoint.cpp (zip reader + restricted unpickler).

StateDict load_state_dict(const std::string& path, const std::string& key) {
  const auto ext = motion::file_extension(path);
  if (ext == ".safetensors") return read_safetensors(path).tensors;
  return read_torch_checkpoint(path, key);
}

StateDict strip_prefix(const StateDict& sd, const std::string& prefix) {
  StateDict out;
  for (const auto& [k, v] : sd)
    if (k.compare(0, prefix.size(), prefix) == 0) out[k.substr(prefix.size())] = v;
  return out;
}

void load_into(torch::nn::Module& module, const StateDict& sd, const std::string& what, bool allow_unused) {
  std::vector<std::string> missing, shape_errors;
  std::set<std::string> used;
  torch::NoGradGuard ng;
  auto assign = [&](const std::string& name, torch::Tensor& dst) {
    auto it = sd.find(name);
    if (it == sd.end()) { missing.push_back(name); return; }
    used.insert(name);
    if (it->second.sizes() != dst.sizes()) {
      shape_errors.push_back(fmt::format("'{}': expected {}, got {}", name, sizes_str(dst.sizes()),
                                         sizes_str(it->second.sizes())));
      return;
    }
    dst.copy_(it->second.to(dst.dtype()));
  };
  for (auto& p : module.named_parameters(true)) assign(p.key(), p.value());
  for (auto& b : module.named_buffers(true)) assign(b.key(), b.value());
  std::vector<std::string> unexpected;
  for (const auto& [k, v] : sd)
    if (!used.count(k)) unexpected.push_back(k);
  if (allow_unused) unexpected.clear();
  if (!missing.empty() || !shape_errors.empty() || !unexpected.empty()) {
    auto head = [](const std::vector<std::string>& v) {
      std::vector<std::string> h(v.begin(), v.begin() + std::min<size_t>(v.size(), 8));
      return fmt::format("{}{}", fmt::join(h, ", "), v.size() > 8 ? fmt::format(" (+{} more)", v.size() - 8) : "");
    };
    std::string msg = what + ": state_dict does not match the model:";
    if (!missing.empty()) msg += fmt::format(" missing {} key(s): {};", missing.size(), head(missing));
    if (!unexpected.empty()) msg += fmt::format(" unexpected {} key(s): {};", unexpected.size(), head(unexpected));
    if (!shape_errors.empty()) msg += fmt::format(" wrong shapes: {};", head(shape_errors));
    msg.pop_back();
    throw Error(msg);
  }
}

StateDict module_state(const torch::nn::Module& module) {
  StateDict out;
  for (const auto& p : module.named_parameters(true)) out[p.key()] = p.value().detach();
  for (const auto& b : module.named_buffers(true)) out[b.key()] = b.value().detach();
  return out;
}

}  // namespace bipo
