// Frame lists: one path per line, comments, blanks, relative paths. Lines that name existing files are the
// interesting ones, so the scratch folder holds a few frames the list can point at.
#include <sstream>

#include "fuzz_target.hpp"
#include "psa/data/dataset.hpp"

PSA_FUZZ_TARGET(frame_list) {
  static const bool prepared = [] {
    const std::string one_point(16, '\0');
    psa::fuzz::write_scratch("000001.bin", one_point);
    psa::fuzz::write_scratch("000001.label", std::string(4, '\0'));
    psa::fuzz::write_scratch("a.pcd.bin", std::string(20, '\0'));
    psa::fuzz::write_scratch("w.npy", std::string_view("\x93NUMPY", 6));
    return true;
  }();
  (void)prepared;
  std::istringstream in{std::string(input)};
  psa::fuzz::expect_clean_rejection([&] {
    const auto frames = psa::data::read_frame_list(in, "fuzz.list", psa::fuzz::scratch_dir());
    for (const auto& f : frames) psa::data::check_frame_id(f.id, f.points.string());
  });
}
