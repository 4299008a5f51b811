#include "args.h"

#include <map>

namespace app {

CLI::Option* add_input(CLI::App& cli, std::string& input) {
  input = "-";
  return cli.add_option("IN", input,
                        "Input: a .npy file, a record stream, a HumanML3D dataset folder, or - "
                        "for stdin (a stream or a .npy image)");
}

CLI::Option* add_output(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("-o,--output", o.output,
                        "Output file: .npy by extension (exactly one record), otherwise a record "
                        "stream; - for stdout")
      ->type_name("FILE");
}

CLI::Option* add_model(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("-m,--model", o.model, "Model checkpoint (.safetensors)")
      ->type_name("FILE")
      ->check(CLI::ExistingFile);
}

CLI::Option* add_device(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("--device", o.device, "Compute device: cpu, cuda, cuda:N or auto (cuda when there is one)")
      ->type_name("DEVICE")
      ->check(CLI::Validator(
          [](std::string& s) -> std::string {
            if (s == "cpu" || s == "cuda" || s == "auto") return "";
            if (s.rfind("cuda:", 0) == 0 && s.size() > 5 &&
                s.find_first_not_of("0123456789", 5) == std::string::npos)
              return "";
            return "bad device '" + s + "' (expected cpu, cuda, cuda:N or auto)";
          },
          "DEVICE"));
}

CLI::Option* add_seed(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("--seed", o.seed, "Random seed: the same seed and input give the same output bytes")
      ->type_name("N");
}

CLI::Option* add_threads(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("--threads", o.threads, "Worker threads (0 = all cores)")
      ->type_name("N")
      ->check(CLI::Range(0, 1024));
}

CLI::Option* add_split(CLI::App& cli, CommonOptions& o) {
  return cli.add_option("--split", o.split, "Split of a dataset-folder input")
      ->check(CLI::IsMember({"train", "val", "test", "train_val", "all"}));
}

CLI::Option* add_log_level(CLI::App& cli) {
  static const std::map<std::string, LogLevel> kLevels = {
      {"quiet", LogLevel::kQuiet}, {"error", LogLevel::kError}, {"warn", LogLevel::kWarn},
      {"info", LogLevel::kInfo},   {"debug", LogLevel::kDebug}};
  return cli
      .add_option_function<std::string>(
          "--log-level", [](const std::string& s) { set_log_level(kLevels.at(s)); },
          "Messages on stderr: quiet, error, warn, info (default; with a progress bar on a "
          "terminal) or debug")
      ->type_name("LEVEL")
      ->check(CLI::IsMember({"quiet", "error", "warn", "info", "debug"}));
}

CLI::Validator positive() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        try {
          size_t end = 0;
          const double v = std::stod(s, &end);
          if (end == s.size() && v > 0 && v < 1e300) return "";
        } catch (const std::exception&) {
        }
        return "expected a number > 0, got " + s;
      },
      "POSITIVE");
}

}  // namespace app
