#include "bipo/model_paths.h"

#include <cstdlib>
#include <filesystem>
#include <system_error>

#ifndef BIPO_MODELS_DIR_DEFAULT
#define BIPO_MODELS_DIR_DEFAULT "models"
#endif
#ifndef BIPO_MODELS_DIR_FROM_EXE
#define BIPO_MODELS_DIR_FROM_EXE "../share/bipo-motion/models"
#endif

namespace fs = std::filesystem;

namespace bipo {
namespace {

bool is_dir(const fs::path& p) {
  std::error_code ec;
  return !p.empty() && fs::is_directory(p, ec);
}

// <folder of the executable>/<rel>, or "" where /proc/self/exe cannot be read.
fs::path beside_executable(const char* rel) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec || exe.empty()) return {};
  return (exe.parent_path() / rel).lexically_normal();
}

}  // namespace

std::string default_models_dir() {
  const char* env = std::getenv("BIPO_MODELS_DIR");
  if (env && *env) return env;
  const fs::path installed_beside = beside_executable(BIPO_MODELS_DIR_FROM_EXE);
  if (is_dir(installed_beside)) return installed_beside.string();
  if (is_dir(BIPO_MODELS_DIR_DEFAULT)) return BIPO_MODELS_DIR_DEFAULT;
#ifdef BIPO_MODELS_DIR_INSTALLED
  if (is_dir(BIPO_MODELS_DIR_INSTALLED)) return BIPO_MODELS_DIR_INSTALLED;
#endif
  return BIPO_MODELS_DIR_DEFAULT;
}

std::string default_model_path() {
  return (fs::path(default_models_dir()) / "bipo.safetensors").string();
}
std::string default_tokenizer_path() {
  return (fs::path(default_models_dir()) / "tokenizer.tok").string();
}
std::string default_evaluator_path() {
  return (fs::path(default_models_dir()) / "evaluator.safetensors").string();
}
std::string default_builtin_text_path() {
  return (fs::path(default_models_dir()) / "builtin_text.safetensors").string();
}

}  // namespace bipo
