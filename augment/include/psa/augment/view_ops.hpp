#pragma once
// The view augmentations of the PSA-SSL pretraining pipeline, each a function of (scene, params, rng) that
// edits the scene in place. Points of a cluster and its box are always transformed together.
#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"

namespace psa::augment {

struct CuboidCropParams {
  double min_fraction = 0.5;     // crop side per xy axis >= this fraction of the cloud's xy extent (reference)
  double max_fraction = 1.0;     // ... and <= this fraction
  double min_aspect = 0.75;      // min/max of the two fractions, redrawn until reached (reference)
  int max_tries = 100;           // attempts for the fractions and for the crop (reference)
  std::size_t min_points = 20000;  // a crop must keep more than this many points (reference: > 20000)
  std::size_t min_cluster_points = 1;  // ... and at least this many cluster points (reference: >= 1)
};
// Crops to an xy cuboid around a random point. Boxes are not changed (reference). When no attempt satisfies the
// limits the scene is left unchanged (the reference keeps its last attempt; we prefer not to shrink the view).
void random_cuboid_crop(Scene& scene, const CuboidCropParams& params, Rng& rng);

// x-flip: y -> -y, heading -> -heading. y-flip: x -> -x, heading -> pi - heading. Each with its own probability.
void world_flip(Scene& scene, double probability_x, double probability_y, Rng& rng);
// Rotation about the z axis through the origin by U(-max, max) radians.
void world_rotation(Scene& scene, double max_angle_rad, Rng& rng);
// Scales points, box centres and box sizes by U(low, high).
void world_scaling(Scene& scene, double low, double high, Rng& rng);
// Per box: moves the box and its cluster's points by U(-max, max) metres in x and, independently, in y.
void local_translation(Scene& scene, double max_offset_m, Rng& rng);
// Per box: rotates the box and its points about the box centre by U(-max, max) radians.
void local_rotation(Scene& scene, double max_angle_rad, Rng& rng);
// Per box: scales the box and its points about the box centre by U(low, high).
void local_scaling(Scene& scene, double low, double high, Rng& rng);

struct DropCuboidsParams {
  int max_cuboids = 5;            // at most this many cuboids (reference)
  double continue_probability = 0.7;  // after each cuboid, another follows with this probability (reference)
  double min_fraction = 0.1;      // cuboid side = xyz extent * U(min, max), one fraction for all axes (reference)
  double max_fraction = 0.15;
};
// Removes the points strictly inside 1..max_cuboids cuboids centred on random points.
void drop_cuboids(Scene& scene, const DropCuboidsParams& params, Rng& rng);

// Wraps every heading to [-pi, pi).
void wrap_headings(Scene& scene);

// Drops boxes whose cluster keeps <= max_points points; their points become kNoCluster. Returns boxes dropped.
std::size_t drop_sparse_boxes(Scene& scene, std::size_t max_points);

}  // namespace psa::augment
