#include "motion/io/file.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <iterator>
#include <random>

#include "motion/core/error.h"

namespace motion {

std::vector<uint8_t> read_file(const std::string& path) {
  std::vector<uint8_t> out;
  if (is_std_stream(path)) {
    std::cin.sync_with_stdio(false);
    char buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, stdin)) > 0) out.insert(out.end(), buf, buf + n);
    if (std::ferror(stdin)) throw Error("reading standard input failed");
    return out;
  }
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(fmt::format("'{}': no such file", path));
  if (std::filesystem::is_directory(path, ec))
    throw Error(fmt::format("'{}': is a directory, expected a file", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(fmt::format("'{}': cannot open: {}", path, std::strerror(errno)));
  in.seekg(0, std::ios::end);
  const auto size = static_cast<size_t>(in.tellg());
  in.seekg(0);
  out.resize(size);
  if (size && !in.read(reinterpret_cast<char*>(out.data()), static_cast<std::streamsize>(size)))
    throw Error(fmt::format("'{}': read failed", path));
  return out;
}

AtomicFile::AtomicFile(const std::string& path, bool binary) : path_(path) {
  if (is_std_stream(path)) return;
  auto mode = std::ios::out | std::ios::trunc;
  if (binary) mode |= std::ios::binary;
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    // A device or FIFO (/dev/null, a named pipe): write to it directly. Renaming a temporary
    // file over it would replace the device with a regular file.
    if (std::filesystem::is_directory(st))
      throw Error(fmt::format("'{}': is a directory, expected an output file", path));
    file_ = std::make_unique<std::ofstream>(path, mode);
    if (!*file_) throw Error(fmt::format("'{}': cannot open for writing: {}", path, std::strerror(errno)));
    direct_ = true;
    return;
  }
  std::random_device rd;
  tmp_path_ = fmt::format("{}.tmp.{}.{:x}", path, static_cast<long>(getpid()), rd());
  file_ = std::make_unique<std::ofstream>(tmp_path_, mode);
  if (!*file_)
    throw Error(fmt::format("'{}': cannot create output file: {}", path, std::strerror(errno)));
}

AtomicFile::~AtomicFile() {
  if (!committed_ && file_ && !direct_) {
    file_->close();
    std::remove(tmp_path_.c_str());
  }
}

std::ostream& AtomicFile::stream() { return file_ ? *file_ : std::cout; }

void AtomicFile::commit() {
  if (committed_) return;
  if (!file_) {
    std::cout.flush();
    if (!std::cout) throw Error("writing standard output failed");
    committed_ = true;
    return;
  }
  file_->flush();
  const bool ok = static_cast<bool>(*file_);
  file_->close();
  if (!ok) throw Error(fmt::format("'{}': write failed (disk full?)", path_));
  if (direct_) {
    committed_ = true;
    return;
  }
  if (std::rename(tmp_path_.c_str(), path_.c_str()) != 0)
    throw Error(fmt::format("'{}': cannot rename temporary file: {}", path_, std::strerror(errno)));
  committed_ = true;
}

void write_file_atomic(const std::string& path, const void* data, size_t size) {
  AtomicFile f(path);
  f.stream().write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  f.commit();
}

std::string file_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace motion
