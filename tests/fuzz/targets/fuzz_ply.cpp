// PLY through PCL (ASCII and binary), with our header checks in front.
#include "fuzz_target.hpp"
#include "psa/data/pcl_formats.hpp"

PSA_FUZZ_TARGET(ply) {
  const auto path = psa::fuzz::write_scratch("frame.ply", input);
  psa::fuzz::expect_clean_rejection([&] {
    const auto lc = psa::data::read_ply(path);
    if (lc.labels && lc.labels->size() != lc.cloud.size()) std::abort();
  });
}
