// Where the shipped defaults are found (models/: bipo.safetensors, tokenizer.tok,
// evaluator.safetensors, builtin_text.safetensors). No torch in this header.
#pragma once

#include <string>

namespace bipo {

// The folder of the shipped models, the first of
//   1. $BIPO_MODELS_DIR, when set and not empty;
//   2. <folder of the running executable>/../share/bipo-motion/models, when that folder exists:
//      the installed layout (`cmake --install` puts the tools in <prefix>/bin and the models in
//      <prefix>/share/bipo-motion/models), so installed tools need no --model;
//   3. the models/ folder of the source tree this library was built from, when it exists;
//   4. <prefix>/share/bipo-motion/models of the install prefix configured at build time, when
//      it exists (a program of its own, linked with an installed libbipo);
// and otherwise the path of 3, so that "no default model" errors name the in-tree location.
// The compiled-in paths come from the build (BIPO_MODELS_DIR_DEFAULT, ..._FROM_EXE, ..._INSTALLED);
// without them, 3 is "models" relative to the working directory.
std::string default_models_dir();
// <models>/bipo.safetensors, <models>/tokenizer.tok, <models>/evaluator.safetensors and
// <models>/builtin_text.safetensors of default_models_dir().
std::string default_model_path();
std::string default_tokenizer_path();
std::string default_evaluator_path();
std::string default_builtin_text_path();

}  // namespace bipo
