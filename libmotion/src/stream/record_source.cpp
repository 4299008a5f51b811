// RecordSource and RecordSink: the inputs and outputs every app accepts (motion/stream/record_source.h).
#include <fmt/format.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <streambuf>

#include "motion/data/dataset.h"
#include "motion/core/error.h"
#include "motion/io/file.h"
#include "motion/stream/record_source.h"
#include "motion/stream/record_stream.h"

namespace motion {
namespace fs = std::filesystem;
namespace {

constexpr uint8_t kNpyMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};

bool is_npy_image(const uint8_t* data, size_t size) {
  return size >= sizeof kNpyMagic && std::memcmp(data, kNpyMagic, sizeof kNpyMagic) == 0;
}

// An unbuffered-by-stdio reader of a file descriptor whose first bytes can be looked at before
// deciding how to parse them (stdin may carry a stream or a .npy image).
class FdBuf : public std::streambuf {
 public:
  explicit FdBuf(int fd, bool owned = false) : fd_(fd), owned_(owned), buf_(1 << 16) {
    setg(buf_.data(), buf_.data(), buf_.data());
  }
  ~FdBuf() override {
    if (owned_) ::close(fd_);
  }

  // Makes at least n bytes (fewer at end of input) available without consuming them.
  size_t peek(uint8_t* dst, size_t n) {
    while (static_cast<size_t>(egptr() - gptr()) < n) {
      const size_t have = egptr() - gptr();
      std::memmove(buf_.data(), gptr(), have);
      setg(buf_.data(), buf_.data(), buf_.data() + have);
      const ssize_t r = read_fd(buf_.data() + have, buf_.size() - have);
      if (r <= 0) break;
      setg(buf_.data(), buf_.data(), buf_.data() + have + r);
    }
    const size_t m = std::min<size_t>(n, egptr() - gptr());
    std::memcpy(dst, gptr(), m);
    return m;
  }

 protected:
  int_type underflow() override {
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    const ssize_t r = read_fd(buf_.data(), buf_.size());
    if (r <= 0) return traits_type::eof();
    setg(buf_.data(), buf_.data(), buf_.data() + r);
    return traits_type::to_int_type(*gptr());
  }
  std::streamsize xsgetn(char* s, std::streamsize n) override {
    std::streamsize done = 0;
    while (done < n) {
      if (gptr() < egptr()) {
        const auto m = std::min<std::streamsize>(n - done, egptr() - gptr());
        std::memcpy(s + done, gptr(), static_cast<size_t>(m));
        gbump(static_cast<int>(m));
        done += m;
        continue;
      }
      // Large reads go straight to the caller's buffer.
      if (n - done >= static_cast<std::streamsize>(buf_.size())) {
        const ssize_t r = read_fd(s + done, static_cast<size_t>(n - done));
        if (r <= 0) break;
        done += r;
        continue;
      }
      if (underflow() == traits_type::eof()) break;
    }
    return done;
  }

 private:
  ssize_t read_fd(char* dst, size_t n) {
    while (true) {
      const ssize_t r = ::read(fd_, dst, n);
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) throw Error(fmt::format("reading standard input failed: {}", std::strerror(errno)));
      return r;
    }
  }
  int fd_;
  bool owned_;
  std::vector<char> buf_;
};

std::vector<uint8_t> read_all(std::istream& in) {
  std::vector<uint8_t> bytes;
  char buf[1 << 16];
  while (true) {
    in.read(buf, sizeof buf);
    const auto g = in.gcount();
    if (g <= 0) break;
    bytes.insert(bytes.end(), buf, buf + g);
  }
  return bytes;
}

std::string stem_of(const std::string& path) { return fs::path(path).stem().string(); }

// Captions of a .npy that sits in a dataset's new_joint_vecs/ or new_joints/ folder.
std::vector<std::string> sibling_captions(const std::string& path) {
  const fs::path p = fs::absolute(fs::path(path));
  const std::string parent = p.parent_path().filename().string();
  if (parent != "new_joint_vecs" && parent != "new_joints") return {};
  const fs::path txt = p.parent_path().parent_path() / "texts" / (p.stem().string() + ".txt");
  std::error_code ec;
  if (!fs::is_regular_file(txt, ec)) return {};
  std::vector<std::string> out;
  for (const auto& c : read_captions(txt.string())) out.push_back(c.text);
  return out;
}

}  // namespace

Record record_from_npy(const NpyArray& a, std::string name, const std::string& what) {
  const bool is_float = a.dtype == DType::kF32 || a.dtype == DType::kF64 || a.dtype == DType::kF16;
  const bool is_int = !is_float && a.dtype != DType::kBool;
  Record r;
  r.name = std::move(name);
  if (is_float && a.shape.size() == 3 && a.shape[2] == 3) {
    r.kind = RecordKind::kJoints;
  } else if (is_float && a.shape.size() == 2) {
    r.kind = RecordKind::kFeatures;
  } else if (is_int && a.shape.size() == 2) {
    r.kind = RecordKind::kTokens;
  } else {
    throw Error(fmt::format("{}: expected joints [T, J, 3] or features [T, D] (float) or tokens "
                            "[P, L] (integer), got {} {}", what, shape_str(a.shape),
                            dtype_name(a.dtype)));
  }
  if (is_float) r.payload = a.dtype == DType::kF32 ? a : make_npy(a.to<float>());
  else r.payload = a.dtype == DType::kI32 ? a : make_npy(a.to<int32_t>());
  return r;
}

struct RecordSource::Impl {
  // Exactly one of these is used.
  std::optional<Record> single;  // a .npy
  bool single_done = false;
  std::unique_ptr<Dataset> dataset;
  std::vector<std::string> ids;
  size_t next_id = 0;
  RecordKind dataset_kind = RecordKind::kFeatures;
  std::unique_ptr<std::istream> stream;  // file or stdin
  std::unique_ptr<FdBuf> fdbuf;
  std::unique_ptr<RecordReader> reader;
};

RecordSource::RecordSource(const std::string& path, const std::string& split,
                           RecordKind dataset_kind)
    : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  if (dataset_kind != RecordKind::kFeatures && dataset_kind != RecordKind::kJoints)
    throw Error(fmt::format("RecordSource: a dataset folder yields features or joints, not {}",
                            record_kind_name(dataset_kind)));
  m.dataset_kind = dataset_kind;
  if (is_std_stream(path)) {
    what_ = "<stdin>";
    m.fdbuf = std::make_unique<FdBuf>(STDIN_FILENO);
    uint8_t head[8];
    const size_t n = m.fdbuf->peek(head, sizeof head);
    if (n == 0) throw Error("<stdin>: empty input, expected a record stream or a .npy image");
    m.stream = std::make_unique<std::istream>(m.fdbuf.get());
    if (is_npy_image(head, n)) {
      const auto bytes = read_all(*m.stream);
      m.single = record_from_npy(parse_npy(bytes.data(), bytes.size(), what_), "stdin", what_);
      return;
    }
    m.reader = std::make_unique<RecordReader>(*m.stream, what_);
    return;
  }
  what_ = fmt::format("'{}'", path);
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    if (!is_dataset_folder(path))
      throw Error(fmt::format("{}: is a folder but not a dataset (no new_joint_vecs/ inside)", what_));
    m.dataset = std::make_unique<Dataset>(path);
    m.ids = m.dataset->split_ids(split);
    return;
  }
  if (!fs::exists(path, ec)) throw Error(fmt::format("{}: no such file", what_));
  // Read through a file descriptor rather than seeking back, so that FIFOs and process
  // substitutions (<(motion-features ...)) work like files.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(fmt::format("{}: cannot open: {}", what_, std::strerror(errno)));
  m.fdbuf = std::make_unique<FdBuf>(fd, true);
  uint8_t head[8] = {};
  const size_t n = m.fdbuf->peek(head, sizeof head);
  m.stream = std::make_unique<std::istream>(m.fdbuf.get());
  if (is_record_stream(head, n)) {
    m.reader = std::make_unique<RecordReader>(*m.stream, what_);
    return;
  }
  if (is_npy_image(head, n) || file_extension(path) == ".npy") {
    const auto bytes = read_all(*m.stream);
    m.stream.reset();
    m.fdbuf.reset();
    Record r = record_from_npy(parse_npy(bytes.data(), bytes.size(), what_), stem_of(path), what_);
    r.captions = sibling_captions(path);
    m.single = std::move(r);
    return;
  }
  throw Error(fmt::format("{}: not a .npy file, a record stream or a dataset folder", what_));
}

RecordSource::~RecordSource() = default;

std::optional<Record> RecordSource::next() {
  auto& m = *impl_;
  if (m.reader) return m.reader->next();
  if (m.dataset) {
    if (m.next_id >= m.ids.size()) return std::nullopt;
    const std::string& id = m.ids[m.next_id++];
    Record r;
    if (m.dataset_kind == RecordKind::kJoints) {
      r = Record::joints(id, m.dataset->joints(id));
      if (r.payload.shape.size() != 3 || r.payload.shape[2] != 3)
        throw Error(fmt::format("'{}/new_joints/{}.npy': expected joints [T, J, 3], got {}",
                                m.dataset->root(), id, shape_str(r.payload.shape)));
    } else {
      r = Record::features(id, m.dataset->features(id));
      if (r.payload.shape.size() != 2)
        throw Error(fmt::format("'{}/new_joint_vecs/{}.npy': expected features [N, D], got {}",
                                m.dataset->root(), id, shape_str(r.payload.shape)));
    }
    r.fps = m.dataset->fps();
    nlohmann::json spans = nlohmann::json::array();
    bool any_span = false;
    for (const auto& c : m.dataset->captions(id)) {
      r.captions.push_back(c.text);
      spans.push_back({c.start, c.end});
      any_span |= c.start != 0.0 || c.end != 0.0;
    }
    if (any_span) r.meta["caption_spans"] = spans;
    return r;
  }
  if (m.single_done || !m.single) return std::nullopt;
  m.single_done = true;
  return std::move(*m.single);
}

int64_t RecordSource::n_known() const {
  const auto& m = *impl_;
  if (m.dataset) return static_cast<int64_t>(m.ids.size());
  if (m.single) return 1;
  return -1;
}

struct RecordSink::Impl {
  std::string path;
  bool npy = false;
  std::optional<Record> npy_record;
  std::unique_ptr<AtomicFile> file;
  std::unique_ptr<RecordWriter> writer;
  int64_t n = 0;
  bool closed = false;
};

RecordSink::RecordSink(const std::string& path) : impl_(std::make_unique<Impl>()) {
  auto& m = *impl_;
  m.path = path;
  m.npy = !is_std_stream(path) && file_extension(path) == ".npy";
  if (!m.npy) {
    m.file = std::make_unique<AtomicFile>(path);
    m.writer = std::make_unique<RecordWriter>(m.file->stream());
  }
}

RecordSink::~RecordSink() = default;

void RecordSink::write(const Record& r) {
  auto& m = *impl_;
  if (m.closed) throw Error(fmt::format("'{}': write after close", m.path));
  if (m.npy) {
    if (m.npy_record)
      throw Error(fmt::format("'{}': a .npy output holds exactly one record, got a second one "
                              "(record {} '{}'); write a record stream instead (-o out.bipo)",
                              m.path, m.n, r.name));
    m.npy_record = r;
  } else {
    try {
      m.writer->write(r);
    } catch (const Error& e) {  // the writer knows the record; the sink knows the file
      throw Error(fmt::format("{}: {} (disk full or over the file size limit?)",
                              is_std_stream(m.path) ? std::string("<stdout>") : "'" + m.path + "'", e.what()));
    }
  }
  ++m.n;
}

void RecordSink::close() {
  auto& m = *impl_;
  if (m.closed) return;
  if (m.npy) {
    if (!m.npy_record) throw Error(fmt::format("'{}': no record to write to the .npy output", m.path));
    write_npy(m.path, m.npy_record->payload);
  } else {
    try {
      m.writer->finish();
    } catch (const Error& e) {
      throw Error(fmt::format("{}: {} (disk full or over the file size limit?)",
                              is_std_stream(m.path) ? std::string("<stdout>") : "'" + m.path + "'", e.what()));
    }
    m.file->commit();
  }
  m.closed = true;
}

int64_t RecordSink::n_written() const { return impl_->n; }

ShardSpec parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  ShardSpec s;
  try {
    size_t a = 0, b = 0;
    if (slash == std::string::npos) throw Error("no slash");
    s.index = std::stoi(text.substr(0, slash), &a);
    s.count = std::stoi(text.substr(slash + 1), &b);
    if (a != slash || b != text.size() - slash - 1) throw Error("trailing characters");
  } catch (const std::exception&) {
    throw Error(fmt::format("--shard: expected I/N (e.g. 0/4), got '{}'", text));
  }
  if (s.count < 1 || s.index < 0 || s.index >= s.count)
    throw Error(fmt::format("--shard {}: expected 0 <= I < N", text));
  return s;
}

std::pair<int64_t, int64_t> shard_range(int64_t total, int index, int count) {
  const int64_t base = total / count, extra = total % count;
  const int64_t begin = index * base + std::min<int64_t>(index, extra);
  return {begin, begin + base + (index < extra ? 1 : 0)};
}

int64_t count_records(const std::string& path, const std::string& split, RecordKind dataset_kind) {
  if (is_std_stream(path))
    throw Error("--shard needs a file or a dataset folder: a stream on stdin cannot be split (save it to a file)");
  RecordSource src(path, split, dataset_kind);
  if (src.n_known() >= 0) return src.n_known();
  int64_t n = 0;
  while (src.next()) ++n;
  return n;
}

}  // namespace motion
