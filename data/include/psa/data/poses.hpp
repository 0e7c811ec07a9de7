#pragma once
// Sensor poses of sequence frames: for frame i of a sequence, the rigid motion that takes points of its LiDAR
// frame into the sequence's world frame (x_world = T_i * x_lidar).
//
// SemanticKITTI: sequences/XX/poses.txt holds one 3 x 4 row-major matrix per scan, the pose of the left camera
// (camera 0) in the first camera frame, and sequences/XX/calib.txt's "Tr:" line is the LiDAR -> camera 0 transform.
// The LiDAR pose is therefore T_i = Tr^-1 * P_i * Tr (its world is the first scan's LiDAR frame when P_0 = I).
// psa-synth writes poses.txt as the sensor's own pose in the scene frame and no calib.txt: a sequence folder
// whose meta.json names psa-synth as its generator reads with Tr = identity. Any other sequence without calib.txt
// is an error, because reading camera poses as LiDAR poses would silently swap the axes.
#include <Eigen/Geometry>

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "psa/data/frame.hpp"

namespace psa::data {

// One pose per non-empty line: 12 finite numbers, a 3 x 4 row-major [R | t] whose R is a rotation (orthonormal to
// 1e-6, determinant +1). psa::Error names `source` and the line otherwise.
std::vector<Eigen::Isometry3d> parse_kitti_poses(std::string_view text, const std::string& source = "");
std::vector<Eigen::Isometry3d> read_kitti_poses(const std::filesystem::path& poses_txt);

// The LiDAR -> camera 0 transform of a SemanticKITTI calib.txt ("Tr:"; KITTI's "Tr_velo_to_cam:" is accepted too).
Eigen::Isometry3d parse_velo_to_cam(std::string_view text, const std::string& source = "");
Eigen::Isometry3d read_velo_to_cam(const std::filesystem::path& calib_txt);

// Camera-frame poses P_i to LiDAR poses Tr^-1 * P_i * Tr.
std::vector<Eigen::Isometry3d> camera_poses_to_lidar(const std::vector<Eigen::Isometry3d>& camera_poses, const Eigen::Isometry3d& velo_to_cam);

struct SequencePoses {
  std::filesystem::path dir;             // the sequence folder (sequences/XX)
  std::vector<Eigen::Isometry3d> lidar;  // LiDAR pose of scan i (velodyne/NNNNNN.bin with NNNNNN = i)
  bool from_camera = true;               // read through calib.txt's Tr; false for psa-synth's LiDAR poses
};

// Reads sequences/XX/poses.txt (+ calib.txt). psa::Error naming the file when poses.txt is missing or bad, when
// calib.txt is missing outside psa-synth data, or when the pose count differs from the number of velodyne/*.bin
// scans ("poses.txt has 4540 poses, velodyne/ has 4541 scans").
SequencePoses read_sequence_poses(const std::filesystem::path& sequence_dir);

// The sequence folder and scan index of a frame in the SemanticKITTI layout (.../XX/velodyne/NNNNNN.bin);
// nullopt for frames of other layouts.
struct SequencePosition {
  std::filesystem::path sequence_dir;
  std::size_t index = 0;
};
std::optional<SequencePosition> sequence_position(const FrameRef& frame);

// The LiDAR pose of every frame, each sequence read once: nullopt for frames outside a sequence layout. With
// `required`, such a frame or a sequence without poses.txt is a psa::Error naming the frame; without it, only a
// poses.txt that exists and is wrong is an error.
std::vector<std::optional<Eigen::Isometry3d>> frame_poses(const std::vector<FrameRef>& frames, bool required);

}  // namespace psa::data
