#include "psa/synth/random.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace psa::synth {
namespace {

std::uint64_t splitmix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b, std::uint64_t c) {
  std::uint64_t h = splitmix(seed);
  h = splitmix(h ^ a);
  h = splitmix(h ^ b);
  return splitmix(h ^ c);
}

int Rng::below(int n) {
  if (n <= 1) return 0;
  // Multiply-shift maps 64 random bits to [0, n); the bias is below 2^-32 for any int n.
  const unsigned __int128 product = static_cast<unsigned __int128>(engine_()) * static_cast<unsigned>(n);
  return static_cast<int>(product >> 64);
}

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // 1 - uniform() lies in (0, 1], so the logarithm is finite.
  const double u1 = 1.0 - uniform(), u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

double Rng::clipped_normal(double stddev, double clip_sigmas) {
  return stddev * std::clamp(normal(), -clip_sigmas, clip_sigmas);
}

double Rng::exponential(double mean) { return -mean * std::log(1.0 - uniform()); }

}  // namespace psa::synth
