// Box caches: the full verifying reader and the header-only reader.
#include "fuzz_target.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/freshness.hpp"

PSA_FUZZ_TARGET(box_cache) {
  const auto path = psa::fuzz::write_scratch("frame.box", input);
  psa::fuzz::expect_clean_rejection([&] {
    const auto bc = psa::cache::read_box_cache(path);
    if (bc.boxes.size() != bc.header.record_count) std::abort();
    for (const auto& b : bc.boxes)
      if (b.tag.empty() || b.cluster < 0) std::abort();
  });
  (void)psa::cache::is_up_to_date(path, psa::FileIdentity{}, 0, 1);
}
