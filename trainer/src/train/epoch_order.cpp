#include "psa/trainer/train/epoch_order.hpp"

#include <numeric>
#include <utility>

#include "psa/augment/random.hpp"

namespace psa::trainer::train {

std::vector<std::size_t> epoch_order(std::size_t frames, std::uint64_t seed, std::uint64_t stream, std::int64_t epoch) {
  std::vector<std::size_t> order(frames);
  std::iota(order.begin(), order.end(), std::size_t{0});
  augment::Rng rng(augment::mix_seed(augment::mix_seed(seed, stream), static_cast<std::uint64_t>(epoch)));
  for (std::size_t i = frames; i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
  return order;
}

}  // namespace psa::trainer::train
