// PCD through PCL (ASCII, binary, binary_compressed), with our header checks in front.
#include "fuzz_target.hpp"
#include "psa/data/pcl_formats.hpp"

PSA_FUZZ_TARGET(pcd) {
  const auto path = psa::fuzz::write_scratch("frame.pcd", input);
  psa::fuzz::expect_clean_rejection([&] {
    const auto lc = psa::data::read_pcd(path);
    if (lc.labels && lc.labels->size() != lc.cloud.size()) std::abort();
  });
}
