#pragma once
// Adjusted Rand index between two labelings of the same points (Hubert & Arabie 1985). Every label value,
// noise (-1) included, is treated as its own group, as scikit-learn's adjusted_rand_score does.
#include <cstdint>
#include <vector>

namespace psa::preprocess {

double adjusted_rand_index(const std::vector<std::int32_t>& a, const std::vector<std::int32_t>& b);

}  // namespace psa::preprocess
