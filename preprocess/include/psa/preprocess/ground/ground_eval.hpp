#pragma once
// Scoring a ground segmentation against SemanticKITTI labels with the two protocols in use:
//  strict    - GT ground = the ground classes (40 road, 44 parking, 48 sidewalk, 49 other-ground,
//              60 lane-marking, 72 terrain); every point counts.
//  patchwork - as strict, plus vegetation (70) below z = -1.2975 m counts as ground; points labelled
//              0 (unlabelled) or 1 (outlier) are left out (the Patchwork/Patchwork++ papers' protocol).
#include <cstdint>
#include <vector>

namespace psa::preprocess {

struct GroundEvalParams {
  std::vector<std::uint16_t> ground_classes{40, 44, 48, 49, 60, 72};  // SemanticKITTI raw ids of ground
  std::uint16_t vegetation_class = 70;      // counted as ground below vegetation_max_z (patchwork protocol)
  double vegetation_max_z = -1.2975;        // m, sensor frame (Patchwork++ evaluation code)
  std::vector<std::uint16_t> excluded_classes{0, 1};  // left out by the patchwork protocol
};

struct BinaryScore {
  std::uint64_t tp = 0, fp = 0, fn = 0, tn = 0;
  std::uint64_t estimated() const { return tp + fp; }  // points called ground
  std::uint64_t actual() const { return tp + fn; }     // GT ground points
  double precision() const;
  double recall() const;
  double f1() const;
  BinaryScore& operator+=(const BinaryScore& o);
};

struct GroundScores {
  BinaryScore strict, patchwork;
  GroundScores& operator+=(const GroundScores& o);
};

// `is_ground_est` per point (1 = ground), `labels` raw SemanticKITTI labels (semantic in the low 16 bits),
// `z` per point. Sizes must match (psa::Error with both numbers otherwise).
GroundScores score_ground(const std::vector<std::uint8_t>& is_ground_est, const std::vector<std::uint32_t>& labels,
                          const std::vector<float>& z, const GroundEvalParams& params = {});

// Share of points on which two ground masks agree.
double mask_agreement(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b);

}  // namespace psa::preprocess
