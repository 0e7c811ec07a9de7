// nuScenes float32x5 .pcd.bin (the ring column must be an integer 0..65535).
#include "fuzz_target.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/nuscenes.hpp"

PSA_FUZZ_TARGET(nuscenes_pcd_bin) {
  const auto path = psa::fuzz::write_scratch("frame.pcd.bin", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_nuscenes_pcd_bin(path); });
  psa::fuzz::expect_clean_rejection([&] {
    psa::data::FrameRef ref{"scene", path, {}, {}, psa::data::FrameFormat::nuscenes};
    (void)psa::data::read_frame(ref);
  });
}
