#include "bipo_train/checkpoint.h"

#include <fmt/format.h>
#include <torch/serialize.h>

#include <filesystem>
#include <system_error>

#include "bipo/error.h"
#include "motion/io/file.h"

namespace fs = std::filesystem;

namespace bipo_train {

using bipo::Error;

// torch's own save_to(path) and save_to(ostream) abort the process on a full disk: the zip
// writer finds the short write in its destructor, where the c10::Error it throws ends in
// std::terminate (and leaves a partial temporary file). So the archive goes through a writer
// function that always reports the whole buffer as written, into an AtomicFile whose commit()
// finds the failed write, removes the temporary file and throws.
void save_state_archive(torch::serialize::OutputArchive& ar, const std::string& path) {
  motion::AtomicFile f(path);
  std::ostream& out = f.stream();
  try {
    ar.save_to([&out](const void* data, size_t n) -> size_t {
      if (out) out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
      return n;
    });
  } catch (const std::exception& e) {
    std::string why = e.what();
    why = why.substr(0, why.find('\n'));  // c10 errors carry a backtrace
    throw Error(fmt::format("'{}': writing the training state failed: {}", path, why));
  }
  try {
    f.commit();
  } catch (const std::exception& e) {
    throw Error(fmt::format("'{}': writing the training state failed (disk full?)", path));
  }
}

void keep_previous_checkpoint(const std::string& last, const std::string& prev) {
  std::error_code ec;
  if (!fs::exists(last, ec)) return;
  fs::remove(prev, ec);
  fs::create_hard_link(last, prev, ec);
  if (!ec) return;
  // No hard links here: a whole copy, renamed into place like every output.
  const auto bytes = motion::read_file(last);
  motion::write_file_atomic(prev, bytes.data(), bytes.size());
}

int64_t state_iteration(const std::string& state) {
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(state);
    torch::Tensor it;
    ar.read("iteration", it);
    return it.item<int64_t>();
  } catch (const std::exception& e) {
    throw Error(fmt::format("'{}': cannot read the training state: {}", state, e.what()));
  }
}

bool match_checkpoint_to_state(const std::string& last, const std::string& prev,
                               const std::string& state,
                               const std::function<int64_t(const std::string&)>& iteration_of) {
  const int64_t want = state_iteration(state);
  const int64_t at_last = iteration_of(last);
  if (at_last == want) return false;
  if (fs::exists(prev) && iteration_of(prev) == want) {
    std::error_code ec;
    fs::rename(prev, last, ec);
    if (ec) throw Error(fmt::format("'{}': cannot rename '{}' into place: {}", last, prev, ec.message()));
    return true;
  }
  throw Error(fmt::format("--resume: '{}' is at iteration {} but '{}' at iteration {}, and no '{}' "
                          "matches it",
                          last, at_last, state, want, prev));
}

void trim_log(const std::string& csv, int64_t iteration) {
  std::error_code ec;
  if (!fs::exists(csv, ec)) return;
  const auto bytes = motion::read_file(csv);
  std::string out;
  size_t pos = 0;
  bool first = true;
  while (pos < bytes.size()) {
    size_t end = pos;
    while (end < bytes.size() && bytes[end] != '\n') ++end;
    const std::string line(bytes.begin() + pos, bytes.begin() + end);
    const bool whole = end < bytes.size();  // a last line without its newline was cut by the kill
    pos = end + 1;
    bool keep = first;  // the header
    first = false;
    if (!keep) {
      try {
        keep = std::stoll(line) <= iteration;
      } catch (const std::exception&) {
        keep = false;
      }
    }
    if (keep && whole) out += line + "\n";
  }
  if (out.size() == bytes.size()) return;
  motion::write_file_atomic(csv, out.data(), out.size());
}

}  // namespace bipo_train
