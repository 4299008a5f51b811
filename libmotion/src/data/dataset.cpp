#include "motion/data/dataset.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/io/npy.h"

namespace motion {
namespace fs = std::filesystem;
namespace {

std::vector<std::string> split_on(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (true) {
    const size_t p = s.find(sep, start);
    if (p == std::string::npos) {
      out.push_back(s.substr(start));
      return out;
    }
    out.push_back(s.substr(start, p - start));
    start = p + 1;
  }
}

std::string strip(const std::string& s) {
  const char* ws = " \t\r\n\v\f";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

// Python float(): accepts "nan", "inf", surrounding spaces; HumanML3D writes "0.0" and "nan".
double parse_float_field(const std::string& s, const std::string& what, const char* field) {
  const std::string t = strip(s);
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (t.empty() || end != t.c_str() + t.size())
    throw Error(fmt::format("{}: bad caption line: {} '{}' is not a number", what, field, s));
  return v;
}

bool is_file(const std::string& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

}  // namespace

Caption parse_caption_line(const std::string& line, const std::string& what) {
  // As HumanML3D's loaders: line.strip().split('#'), fields 0..3, NaN start/end read as 0.
  const auto f = split_on(strip(line), '#');
  if (f.size() < 4)
    throw Error(fmt::format("{}: bad caption line: expected 'caption#tokens#start#end', got {} "
                            "field(s) in '{}'", what, f.size(), strip(line)));
  Caption c;
  c.text = f[0];
  std::istringstream toks(f[1]);
  for (std::string t; toks >> t;) c.tokens.push_back(t);
  c.start = parse_float_field(f[2], what, "start");
  c.end = parse_float_field(f[3], what, "end");
  if (std::isnan(c.start)) c.start = 0.0;
  if (std::isnan(c.end)) c.end = 0.0;
  if (!std::isfinite(c.start) || !std::isfinite(c.end) || c.start < 0 || c.end < 0)
    throw Error(fmt::format("{}: bad caption line: start/end must be >= 0 seconds, got {} and {}",
                            what, f[2], f[3]));
  return c;
}

std::string format_caption_line(const Caption& c) {
  std::string tokens;
  for (size_t i = 0; i < c.tokens.size(); ++i) tokens += (i ? " " : "") + c.tokens[i];
  // Python's str(float): "0.0", "2.5".
  const auto num = [](double v) {
    return v == std::floor(v) && std::fabs(v) < 1e15 ? fmt::format("{:.1f}", v) : fmt::format("{}", v);
  };
  return fmt::format("{}#{}#{}#{}", c.text, tokens, num(c.start), num(c.end));
}

std::vector<Caption> read_captions(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("'{}': cannot open caption file", path));
  std::vector<Caption> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (strip(line).empty()) continue;
    out.push_back(parse_caption_line(line, fmt::format("'{}' line {}", path, n)));
  }
  return out;
}

Dataset::Dataset(std::string root) : root_(std::move(root)) {
  while (root_.size() > 1 && root_.back() == '/') root_.pop_back();
  std::error_code ec;
  if (!fs::is_directory(root_, ec)) throw Error(fmt::format("'{}': no such dataset folder", root_));
  if (!fs::is_directory(root_ + "/new_joint_vecs", ec))
    throw Error(fmt::format("'{}': not a HumanML3D-layout dataset folder (no new_joint_vecs/)", root_));
  // KIT-ML has 251-dim features at 12.5 fps; HumanML3D 263 at 20 fps. Look at Mean.npy, else
  // at the first feature file.
  std::string probe = mean_path();
  if (!is_file(probe)) {
    probe.clear();
    for (const auto& e : fs::directory_iterator(root_ + "/new_joint_vecs", ec)) {
      if (e.path().extension() == ".npy") {
        probe = e.path().string();
        break;
      }
    }
  }
  if (!probe.empty()) {
    const auto a = read_npy(probe);
    if (!a.shape.empty() && a.shape.back() == 251) fps_ = 12.5;
  }
}

std::vector<std::string> Dataset::split_ids(const std::string& split,
                                            std::vector<std::string>* missing) const {
  static const char* kSplits[] = {"train", "val", "test", "train_val", "all"};
  bool known = false;
  for (const char* s : kSplits) known |= split == s;
  if (!known)
    throw Error(fmt::format("'{}': unknown split '{}' (expected train, val, test, train_val or all)",
                            root_, split));
  std::vector<std::string> ids;
  const std::string split_file = fmt::format("{}/{}.txt", root_, split);
  if (!is_file(split_file)) {
    if (split != "all")
      throw Error(fmt::format("'{}': split file '{}.txt' not found", root_, split));
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root_ + "/new_joint_vecs", ec))
      if (e.path().extension() == ".npy") ids.push_back(e.path().stem().string());
    std::sort(ids.begin(), ids.end());
    return ids;
  }
  std::ifstream in(split_file);
  if (!in) throw Error(fmt::format("'{}': cannot open split file", split_file));
  for (std::string line; std::getline(in, line);) {
    const std::string id = strip(line);
    if (id.empty()) continue;
    if (is_file(fmt::format("{}/new_joint_vecs/{}.npy", root_, id))) ids.push_back(id);
    else if (missing) missing->push_back(id);
  }
  return ids;
}

FloatArray Dataset::features(const std::string& id) const {
  return read_npy_f32(fmt::format("{}/new_joint_vecs/{}.npy", root_, id));
}

FloatArray Dataset::joints(const std::string& id) const {
  return read_npy_f32(fmt::format("{}/new_joints/{}.npy", root_, id));
}

std::vector<Caption> Dataset::captions(const std::string& id) const {
  const std::string p = fmt::format("{}/texts/{}.txt", root_, id);
  if (!is_file(p)) return {};
  return read_captions(p);
}

bool Dataset::has_stats() const { return is_file(mean_path()) && is_file(std_path()); }
std::string Dataset::mean_path() const { return root_ + "/Mean.npy"; }
std::string Dataset::std_path() const { return root_ + "/Std.npy"; }

bool is_dataset_folder(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path + "/new_joint_vecs", ec);
}

}  // namespace motion
