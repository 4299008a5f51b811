// The common flags of the motion-* tools. Each is registered by exactly one function, so it is
// spelled, typed and documented the same in every tool (llama.cpp common/arg).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>

#include "app.h"

namespace app {

struct CommonOptions {
  std::string output = "-";     // -o/--output: "-" = stdout
  std::string model;            // --model: checkpoint path
  std::string device = "cpu";   // --device: cpu, cuda, cuda:N
  uint64_t seed = 0;            // --seed
  int threads = 0;              // --threads: 0 = all cores
  std::string split = "all";    // --split for dataset-folder inputs
};

// Positional IN: a .npy, a record stream, a dataset folder or "-" (stdin, the default).
CLI::Option* add_input(CLI::App& cli, std::string& input);
// -o/--output FILE: ".npy" by extension (exactly one record), else a record stream; "-" = stdout.
CLI::Option* add_output(CLI::App& cli, CommonOptions& o);
CLI::Option* add_model(CLI::App& cli, CommonOptions& o);
CLI::Option* add_device(CLI::App& cli, CommonOptions& o);
CLI::Option* add_seed(CLI::App& cli, CommonOptions& o);
CLI::Option* add_threads(CLI::App& cli, CommonOptions& o);
// --split NAME for dataset-folder inputs: train, val, test, train_val, all.
CLI::Option* add_split(CLI::App& cli, CommonOptions& o);
// --log-level quiet|error|warn|info|debug; applied as soon as it is parsed.
CLI::Option* add_log_level(CLI::App& cli);

// A validator for numbers that must be > 0: "expected a number > 0, got -2".
CLI::Validator positive();

}  // namespace app
