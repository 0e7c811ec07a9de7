// Cluster caches: the full verifying reader, the header-only reader and the resume check.
#include "fuzz_target.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"

PSA_FUZZ_TARGET(cluster_cache) {
  const auto path = psa::fuzz::write_scratch("frame.clu", input);
  psa::fuzz::expect_clean_rejection([&] {
    const auto cc = psa::cache::read_cluster_cache(path);
    if (cc.labels.size() != cc.header.point_count || cc.cluster_sizes.size() != cc.counts.clusters) std::abort();
  });
  psa::fuzz::expect_clean_rejection([&] { (void)psa::cache::read_cache_header(path); });
  (void)psa::cache::is_up_to_date(path, psa::FileIdentity{}, 0);  // noexcept: must not terminate
}
