#include "bipo/token_io.h"

#include <fmt/format.h>

#include "bipo/error.h"
#include "bipo/transformer.h"

namespace bipo {

torch::Tensor tokens_from_record(const motion::Record& r) {
  const std::string who = fmt::format("record '{}'", r.name);
  if (r.kind != motion::RecordKind::kTokens)
    throw Error(fmt::format("{}: expected tokens, got {}", who, motion::record_kind_name(r.kind)));
  const auto a = r.payload.to<int64_t>();
  if (a.ndim() != 2 || a.dim(0) != kNumParts || a.dim(1) < 1)
    throw Error(fmt::format("{}: tokens must be (6, L) with L >= 1, got {}", who, motion::shape_str(a.shape)));
  auto t = torch::from_blob(const_cast<int64_t*>(a.ptr()), {a.dim(0), a.dim(1)}, torch::kLong).clone();
  const int64_t lo = t.min().item<int64_t>(), hi = t.max().item<int64_t>();
  if (lo < 0 || hi >= kNumCodes)
    throw Error(fmt::format("{}: token ids must be codes 0..{}, got [{}, {}] (tokens from another tokenizer?)",
                            who, kNumCodes - 1, lo, hi));
  return t;
}

motion::Record record_from_tokens(const std::string& name, const torch::Tensor& tokens) {
  if (tokens.dim() != 2 || tokens.size(0) != kNumParts)
    throw Error(fmt::format("tokens for '{}' must be [6, L], got {}", name, shape_of(tokens)));
  auto t = tokens.to(torch::kInt).contiguous();
  motion::Array<int32_t> a({t.size(0), t.size(1)});
  std::memcpy(a.ptr(), t.data_ptr<int32_t>(), sizeof(int32_t) * a.numel());
  auto r = motion::Record::tokens(name, a);
  r.meta["n_frames"] = 4 * t.size(1);
  return r;
}

std::pair<std::string, int64_t> parse_prompt_line(const std::string& line) {
  std::string text = line;
  int64_t length = 0;
  const auto hash = line.rfind('#');
  if (hash != std::string::npos) {
    text = line.substr(0, hash);
    const auto num = line.substr(hash + 1);
    size_t used = 0;
    try {
      length = std::stoll(num, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != num.size() || length <= 0)
      throw Error(fmt::format("bad length '{}' in prompt '{}' (expected text#frames, e.g. 'a man walks#120')",
                              num, line));
  }
  check_prompt(text);
  return {text, length};
}

void check_prompt(const std::string& text) {
  if (text.find_first_not_of(" \t\r\n") == std::string::npos) throw Error("empty prompt text");
  if (text.size() > 1000)
    throw Error(fmt::format("prompt text is too long ({} characters, at most 1000)", text.size()));
}

}  // namespace bipo
