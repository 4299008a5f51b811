#include <fmt/format.h>

#include "bipo/error.h"
#include "bipo/state_dict.h"

namespace bipo {

// TODO(tokenizer issue): a zip reader plus a restricted unpickler for torch.save() files.
// torch::pickle_load cannot read them (it fails on the OrderedDict state of a state_dict).
StateDict read_torch_checkpoint(const std::string& path, const std::string& key) {
  throw Error(fmt::format("'{}': reading PyTorch checkpoints (key '{}') is not implemented yet", path, key));
}

}  // namespace bipo
