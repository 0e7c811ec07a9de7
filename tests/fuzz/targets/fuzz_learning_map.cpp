// Learning-map YAML (data/maps/*.yaml layout) and lookups over the whole raw id range.
#include "fuzz_target.hpp"
#include "psa/data/learning_map.hpp"

PSA_FUZZ_TARGET(learning_map) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto map = psa::data::LearningMap::from_yaml(input, "fuzz.yaml");
    for (std::uint32_t raw = 0; raw < 300; ++raw)
      if (map.map(raw) >= map.num_classes()) std::abort();
  });
}
