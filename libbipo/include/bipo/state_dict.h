// Loading and saving named tensors: safetensors files and PyTorch checkpoints saved with
// torch.save (zip format), such as the official BiPO `{'net': state_dict}` files.
#pragma once

#include <torch/torch.h>

#include <map>
#include <string>

namespace bipo {

// Ordered by key. Tensors are CPU, contiguous, in the file's dtype.
using StateDict = std::map<std::string, torch::Tensor>;

struct NamedTensors {
  StateDict tensors;
  std::map<std::string, std::string> metadata;  // safetensors __metadata__ (empty for .pth)
};

// Reads a .safetensors file. Throws bipo::Error naming the file on a bad header, overlapping
// or out-of-range offsets, an unknown dtype, or a truncated file.
NamedTensors read_safetensors(const std::string& path);
// Writes atomically. Metadata values are strings.
void write_safetensors(const std::string& path, const StateDict& tensors,
                       const std::map<std::string, std::string>& metadata = {});

// Reads a torch.save() zip checkpoint. `key` selects a nested dict ("net", "trans"); empty =
// the top-level object must itself be a dict of tensors.
StateDict read_torch_checkpoint(const std::string& path, const std::string& key = "");

// Either format, by extension (.safetensors, else torch zip). For .pth, `key` as above; for
// safetensors it is ignored.
StateDict load_state_dict(const std::string& path, const std::string& key = "");

// Removes `prefix` from every key that has it ("vqvae." -> ""), dropping keys without it.
StateDict strip_prefix(const StateDict& sd, const std::string& prefix);

// Copies `sd` into the module's parameters and buffers by name. Every module key must be present
// with the same shape, and (unless allow_unused) every sd key must be used. Throws bipo::Error
// listing missing, unexpected and mis-shaped keys ("'Root_head.weight': expected [513, 24], got
// [512, 24]").
void load_into(torch::nn::Module& module, const StateDict& sd, const std::string& what,
               bool allow_unused = false);
// The module's parameters and buffers as a StateDict (for saving).
StateDict module_state(const torch::nn::Module& module);

}  // namespace bipo
