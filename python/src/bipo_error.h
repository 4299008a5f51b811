// bipo::Error without torch where the module is built without LibTorch.
#pragma once

#if BIPO_PYTHON_HAS_MODEL
#include "bipo/error.h"
namespace bipo_py {
using LibraryError = bipo::Error;
}
#else
#include "motion/core/error.h"
namespace bipo_py {
using LibraryError = motion::Error;
}
#endif
