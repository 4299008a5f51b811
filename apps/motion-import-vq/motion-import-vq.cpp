// motion-import-vq: an official BiPO/ParCo VQ-VAE checkpoint (torch.save {'net': state_dict},
// read directly, no Python needed) + its normalization statistics -> our tokenizer file.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <fstream>

#include "common/app.h"
#include "bipo/error.h"
#include "bipo/tokenizer.h"

int main(int argc, char** argv) {
  return app::run("motion-import-vq", [&] {
    CLI::App cli{"Imports an official part VQ-VAE checkpoint as a bipo tokenizer."};
    std::string weights, output, config, mean, std_path;
    cli.add_option("weights", weights, "official .pth ({'net': state_dict}) or its safetensors export")
        ->required();
    cli.add_option("-o,--output", output, "tokenizer file to write")->required();
    cli.add_option("--config", config,
                   "architecture JSON (ours, the official option names, or a file with a 'vq' "
                   "object); default: the released BiPO configuration");
    cli.add_option("--mean", mean, "mean.npy the model was trained with (the evaluator's meta/mean.npy)")
        ->required();
    cli.add_option("--std", std_path, "std.npy the model was trained with")->required();
    cli.set_version_flag("--version", BIPO_VERSION);
    CLI11_PARSE(cli, argc, argv);

    bipo::VQConfig cfg = bipo::VQConfig::paper();
    if (!config.empty()) {
      std::ifstream f(config);
      if (!f) throw bipo::Error(fmt::format("'{}': cannot open the config", config));
      nlohmann::json j;
      try {
        j = nlohmann::json::parse(f);
      } catch (const std::exception& e) {
        throw bipo::Error(fmt::format("'{}': {}", config, e.what()));
      }
      cfg = bipo::VQConfig::from_json(j.contains("vq") ? j.at("vq") : j);
    }
    const auto tok = bipo::Tokenizer::from_official(weights, cfg, motion::Normalizer::load(mean, std_path));
    fmt::print(stderr, "{}: tokenizer {}\n", output, tok.save(output));
    return 0;
  });
}
