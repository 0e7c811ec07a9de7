#pragma once
// Seeded random numbers whose output is the same on every standard library: the engine (xoshiro256**,
// seeded through SplitMix64) and the transforms to uniform and normal values are written out here, because
// the std:: distributions are implementation-defined. A (seed, frame) pair always gives the same stream.
#include <cstdint>
#include <string_view>

namespace psa::augment {

// Mixes a base seed with a stream id (SplitMix64 finaliser), e.g. (seed, view index).
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream);
// Seed of one frame: the base seed mixed with a hash of the frame id, so it does not depend on frame order.
std::uint64_t frame_seed(std::uint64_t seed, std::string_view frame_id);

class Rng {
 public:
  explicit Rng(std::uint64_t seed);

  std::uint64_t bits();
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(bits() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n); n must be positive (rejection sampling, no modulo bias).
  std::uint64_t below(std::uint64_t n);
  bool chance(double p) { return uniform() < p; }
  // Standard normal by Box-Muller (one value per call, the pair's second value is discarded for simplicity).
  double normal();
  // Index drawn with the given non-negative weights (at least one positive).
  std::size_t weighted(const double* weights, std::size_t count);

 private:
  std::uint64_t s_[4];
};

}  // namespace psa::augment
