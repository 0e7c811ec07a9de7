// The plain per-point side files: .i32 label/index exports and .ring.u16 ring side files.
#include "fuzz_target.hpp"
#include "psa/common/cache/labels_i32.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/ring_sidecar.hpp"

PSA_FUZZ_TARGET(side_files) {
  const auto i32 = psa::fuzz::write_scratch("frame.i32", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::cache::read_i32_file(i32, static_cast<std::int64_t>(input.size() / 4)); });
  // A frame whose ring side file is the input: exercises the count check and the organised-scan ring repair.
  const std::size_t points = input.size() / 2;
  const auto bin = psa::fuzz::write_scratch("frame.bin", std::string(points * 16, '\0'));
  const auto rings = psa::fuzz::write_scratch("frame.bin.ring.u16", input);
  psa::fuzz::expect_clean_rejection([&] {
    psa::data::FrameRef ref{"00/000000", bin, {}, rings, psa::data::FrameFormat::kitti};
    const auto f = psa::data::read_frame(ref);
    if (f.cloud.has_ring() && f.cloud.ring.size() != f.cloud.size()) std::abort();
  });
}
