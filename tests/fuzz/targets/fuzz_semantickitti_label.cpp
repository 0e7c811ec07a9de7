// SemanticKITTI uint32 .label files, alone and paired with a frame whose point count may disagree.
#include "fuzz_target.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/kitti.hpp"

PSA_FUZZ_TARGET(semantickitti_label) {
  const auto path = psa::fuzz::write_scratch("frame.label", input);
  psa::fuzz::expect_clean_rejection([&] { (void)psa::data::read_semantickitti_labels(path); });
  // A frame of as many points as the label file would hold if whole, so both the match and mismatch paths run.
  const std::size_t points = input.size() / 4;
  const std::string frame(points * 16, '\0');
  const auto bin = psa::fuzz::write_scratch("frame.bin", frame);
  psa::fuzz::expect_clean_rejection([&] {
    psa::data::FrameRef ref{"00/000000", bin, path, {}, psa::data::FrameFormat::semantickitti};
    const auto f = psa::data::read_frame(ref);
    if (f.labels && f.labels->size() != f.cloud.size()) std::abort();
  });
}
