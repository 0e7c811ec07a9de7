#pragma once
// Seeded random numbers with portable output: std::mt19937_64 is fully specified by the standard, but the
// std:: distributions are not, so the transforms to uniform, normal and exponential values are our own.
// Every frame gets its own generator seeded from (seed, sequence, frame), so output does not depend on
// how frames are spread over threads.
#include <cstdint>
#include <random>

namespace psa::synth {

// Mixes a base seed with up to three stream ids (SplitMix64 finaliser), e.g. (seed, sequence, frame).
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0, std::uint64_t c = 0);

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  std::uint64_t bits() { return engine_(); }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n); n must be positive.
  int below(int n);
  // Uniform integer in [lo, hi], inclusive.
  int between(int lo, int hi) { return lo + below(hi - lo + 1); }
  bool chance(double p) { return uniform() < p; }
  // Standard normal (Box-Muller; the second value of each pair is kept for the next call).
  double normal();
  double normal(double mean, double stddev) { return mean + stddev * normal(); }
  // Normal with the given standard deviation, clipped to +-clip_sigmas standard deviations.
  double clipped_normal(double stddev, double clip_sigmas);
  // Exponential with the given mean.
  double exponential(double mean);

 private:
  std::mt19937_64 engine_;
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace psa::synth
