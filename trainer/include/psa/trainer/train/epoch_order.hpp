#pragma once
// The frame order of one training epoch: a Fisher-Yates shuffle seeded by (seed, stream, epoch), so a run resumed
// at any step finds the same frames, and two loops with different `stream` values do not share an order.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace psa::trainer::train {

std::vector<std::size_t> epoch_order(std::size_t frames, std::uint64_t seed, std::uint64_t stream, std::int64_t epoch);

}  // namespace psa::trainer::train
