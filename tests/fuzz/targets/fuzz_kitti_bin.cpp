// KITTI float32x4 .bin, straight and through read_frame() (non-finite counting and the reject policy).
#include "fuzz_target.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/kitti.hpp"

PSA_FUZZ_TARGET(kitti_bin) {
  const auto path = psa::fuzz::write_scratch("frame.bin", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_kitti_bin(path); });
  psa::fuzz::expect_clean_rejection([&] {
    psa::data::FrameRef ref{"00/000000", path, {}, {}, psa::data::FrameFormat::kitti};
    psa::data::ReadFrameParams params;
    params.nonfinite = psa::data::NonFinitePolicy::reject;
    (void)psa::data::read_frame(ref, params);
  });
}
