// KITTI calib text; what parses must write and parse back to the same matrices, and map points both ways.
#include "fuzz_target.hpp"
#include "psa/data/kitti_object.hpp"

PSA_FUZZ_TARGET(kitti_calib) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto calib = psa::data::parse_kitti_calib(input, "fuzz.txt");
    const auto again = psa::data::parse_kitti_calib(psa::data::kitti_calib_to_text(calib), "again.txt");
    if (again.R0_rect != calib.R0_rect || again.Tr_velo_to_cam != calib.Tr_velo_to_cam || again.P[2] != calib.P[2]) std::abort();
    (void)calib.rect_to_lidar(calib.lidar_to_rect(Eigen::Vector3d(10, 1, -1)));
    (void)calib.project(Eigen::Vector3d(1, 1, 10));
  });
}
