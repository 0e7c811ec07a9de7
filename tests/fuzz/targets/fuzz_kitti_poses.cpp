// KITTI / SemanticKITTI poses.txt and calib.txt's Tr: what parses must be rigid (rotation part orthonormal) and
// turn camera poses into LiDAR poses and back.
#include <cstdlib>

#include "fuzz_target.hpp"
#include "psa/data/poses.hpp"

PSA_FUZZ_TARGET(kitti_poses) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto poses = psa::data::parse_kitti_poses(input, "poses.txt");
    for (const auto& p : poses)
      if ((p.linear().transpose() * p.linear() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-5) std::abort();
  });
  psa::fuzz::expect_clean_rejection([&] {
    const Eigen::Isometry3d tr = psa::data::parse_velo_to_cam(input, "calib.txt");
    const auto lidar = psa::data::camera_poses_to_lidar({Eigen::Isometry3d::Identity(), tr}, tr);
    if ((lidar[0].matrix() - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff() > 1e-6) std::abort();
  });
}
