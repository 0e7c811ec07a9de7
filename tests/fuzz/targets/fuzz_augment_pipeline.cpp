// The view-augmentation pipeline YAML (augment ViewPipeline::from_yaml).
#include "fuzz_target.hpp"
#include "psa/augment/pipeline.hpp"

PSA_FUZZ_TARGET(augment_pipeline) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto pipeline = psa::augment::ViewPipeline::from_yaml(input, "fuzz.yaml");
    (void)pipeline.describe();
  });
}
