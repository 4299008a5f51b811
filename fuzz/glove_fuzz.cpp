// libFuzzer target for the GloVe side pickles of the T2M evaluator (our_vab_words.pkl, a list of
// str, and our_vab_idx.pkl, a dict str -> int): read_pickle_str_list and
// read_pickle_str_int_dict. Any input either reads or throws motion::Error.
#include <cstddef>
#include <cstdint>

#include "fuzz_file.h"
#include "motion/core/error.h"
#include "motion/text/word_vectorizer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_temp(data, size, ".pkl");
  try {
    (void)motion::read_pickle_str_list(path);
  } catch (const motion::Error&) {
  }
  try {
    (void)motion::read_pickle_str_int_dict(path);
  } catch (const motion::Error&) {
  }
  return 0;
}
