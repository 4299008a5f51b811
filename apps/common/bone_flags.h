// --bone-lengths: the one flag that chooses the bone-length projection of decoded joints
// (motion/core/bone_lengths.h), registered the same way by every tool that draws or exports.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "motion/core/bone_lengths.h"

namespace app {

// --bone-lengths clip|skeleton|off into `mode`, whose value on entry is the tool's default.
CLI::Option* add_bone_lengths(CLI::App& cli, std::string& mode);

// The projection of one record's joints [T, J, 3] by `mode` (a value add_bone_lengths accepted).
motion::FloatArray apply_bone_lengths(const std::string& mode, const motion::FloatArray& joints);

}  // namespace app
