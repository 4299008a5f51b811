// Internals of the synthetic generator shared by its source files.
#pragma once

#include <cstdint>

#include "motion/data/synthetic.h"

namespace motion {
namespace synth {

// splitmix64: the same numbers on every platform (std:: distributions are not portable).
class Rng {
 public:
  explicit Rng(uint64_t seed) : s_(seed) {}
  uint64_t next() {
    uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int range(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(next() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool coin(double p = 0.5) { return uniform() < p; }

 private:
  uint64_t s_;
};

// A seed for item `index` of a run seeded with `seed`.
inline uint64_t mix_seed(uint64_t seed, uint64_t index) {
  Rng r(seed ^ (0xD1B54A32D192ED03ull * (index + 1)));
  r.next();
  return r.next();
}

// The shortest duration (s) that fits the action's repetitions.
double action_min_seconds(const ActionParams& a);

}  // namespace synth
}  // namespace motion
