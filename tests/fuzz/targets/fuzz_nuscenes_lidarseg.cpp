// nuScenes lidarseg uint8 label files, alone and against a frame of a nearby point count.
#include "fuzz_target.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/nuscenes.hpp"

PSA_FUZZ_TARGET(nuscenes_lidarseg) {
  const auto path = psa::fuzz::write_scratch("token_lidarseg.bin", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_nuscenes_lidarseg(path); });
  // The first byte picks a point count near the label count, so mismatches of either sign are exercised.
  const std::size_t points = input.empty() ? 0 : input.size() - 1 + static_cast<unsigned char>(input[0]) % 3;
  const auto bin = psa::fuzz::write_scratch("frame.pcd.bin", std::string(points * 20, '\0'));
  psa::fuzz::expect_clean_rejection([&] {
    psa::data::FrameRef ref{"scene", bin, path, {}, psa::data::FrameFormat::nuscenes};
    (void)psa::data::read_frame(ref);
  });
}
