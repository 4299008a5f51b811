// motion-text: captions -> condition vectors [N, dim] (.npy), or CLIP token ids.
//
//   motion-text "a person walks" "a person jumps" -o text.npy           (built-in encoder)
//   motion-text --text-encoder clip:ViT-B-32.pt --device auto < captions.txt > text.npy
//   motion-text --tokens --clip-vocab bpe_simple_vocab_16e6.txt.gz "a person walks"
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <iostream>

#include "bipo/text_cache.h"
#include "bipo/text_encoder.h"
#include "common/app.h"
#include "motion/core/array.h"
#include "motion/text/clip_tokenizer.h"
#include "motion/core/error.h"
#include "motion/io/npy.h"

int main(int argc, char** argv) {
  return app::run("motion-text", [&]() -> int {
    CLI::App cli{
        "Encodes captions (arguments, else one per stdin line) to a float32 .npy [N, dim]."};
    std::vector<std::string> captions;
    std::string out = "-", spec = "builtin", vocab, device = "cpu", cache_dir;
    bool tokens = false;
    cli.add_option("captions", captions, "Captions; without any, one per line of stdin");
    cli.add_option("-o,--output", out, "Output .npy, or - for stdout");
    cli.add_option("--text-encoder", spec,
                   "clip:PATH/ViT-B-32.pt, clip-state:PATH, builtin or builtin:PATH");
    cli.add_option("--clip-vocab", vocab,
                   "CLIP's bpe_simple_vocab_16e6.txt.gz (default: beside the weights)");
    cli.add_option("--device", device, "cpu, cuda, cuda:N or auto");
    cli.add_option("--cache", cache_dir,
                   "Folder of the on-disk text cache (encode each caption once)");
    cli.add_flag("--tokens", tokens,
                 "Print each caption's 77 CLIP token ids (needs --clip-vocab) instead");
    CLI11_PARSE(cli, argc, argv);
    if (captions.empty()) {
      std::string line;
      while (std::getline(std::cin, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        captions.push_back(line);
      }
    }
    if (tokens) {
      if (vocab.empty())
        throw motion::Error("--tokens needs --clip-vocab PATH/bpe_simple_vocab_16e6.txt.gz");
      const motion::ClipTokenizer tok(vocab);
      for (const auto& c : captions) fmt::print("{}\n", fmt::join(tok.tokenize(c), " "));
      return 0;
    }
    auto enc = bipo::make_text_encoder(spec, vocab, device);
    const auto emb =
        cache_dir.empty()
            ? enc->encode(captions)
            : bipo::encode_cached(*enc, captions, bipo::text_cache_path(cache_dir, *enc));
    const auto c = emb.contiguous();
    motion::FloatArray a({c.size(0), c.size(1)});
    std::copy(c.data_ptr<float>(), c.data_ptr<float>() + c.numel(), a.data.begin());
    motion::write_npy(out, a);
    return 0;
  });
}
