#pragma once
// Small-object sampling (data.small_object_sampling, docs/augment.md): beam-pattern re-rendering thins pedestrians
// and cyclists out of the pretraining views, so before the views are drawn, clusters of person or cyclist size
// from a database (built from the training frames' caches) are pasted into the scene with their boxes. Each object
// is turned about the sensor's vertical axis (its range and elevation, and so the scan pattern it was captured
// with, stay as they were), moved along its ray by up to range_jitter, and set on the scene's ground there. A
// placement is kept only where the box stays `clearance` away from every box of the scene and of the objects
// pasted before, and holds no clustered point and at most max_clutter_points other points above the ground (so
// nothing lands inside a wall or a tree, whether or not its cluster kept a box).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "psa/augment/random.hpp"
#include "psa/augment/scene.hpp"
#include "psa/common/config.hpp"

namespace psa::augment {

struct SmallObjectParams {
  bool enabled = false;          // paste small objects before the views are drawn
  int max_objects = 8;           // objects pasted per scene at most
  int attempts = 6;              // placements tried per object before it is given up
  double max_length = 2.2;       // m: largest box length of a database object (a cyclist with its bicycle)
  double max_width = 1.2;        // m: largest box width
  double min_height = 0.9;       // m: box height range of a standing or riding person
  double max_height = 2.2;       // m
  int min_points = 30;           // points a database object needs (fewer vanish in re-rendering anyway)
  double max_range = 40.0;       // m: database objects farther than this from their sensor are left out
  double range_jitter = 2.0;     // m: the pasted object's range differs from its original one by at most this
  double clearance = 0.3;        // m: gap kept to every other box, in the bird's-eye view
  double ground_radius = 1.5;    // m: scene points within this BEV radius of the new position give its ground height
  double ground_margin = 0.15;   // m: clustered scene points this far above the ground inside the new box block the placement
  int max_clutter_points = 10;   // unclustered points allowed there (grass, noise, ground clusters without a box);
                                 // more mean a wall or a bush whose cluster was rejected, and block it too
  int database_frames = 200;     // psa-train: frames, evenly spread over the training set, read into the database

  config::Params bind();         // keys without prefix
  void bind(config::Params& into, const std::string& prefix);  // the same keys, each prefixed, into `into`
  void validate() const;         // psa::UsageError naming the value
};

struct SmallObject {
  PointCloud points;  // sensor frame of the scene it came from
  Box3D box;
};

// Objects of person or cyclist size; deterministic order (the order they were added).
class SmallObjectDatabase {
 public:
  // Adds every box of `scene` whose size passes `params` and whose cluster has at least min_points points.
  // Returns how many were added.
  std::size_t add(const Scene& scene, const SmallObjectParams& params);
  const std::vector<SmallObject>& objects() const { return objects_; }
  std::size_t size() const { return objects_.size(); }
  bool empty() const { return objects_.empty(); }

 private:
  std::vector<SmallObject> objects_;
};

// Pastes up to max_objects database objects into `scene` (see the file comment); pasted clusters get the ids after
// the largest one in the scene, in pasting order. Scene points inside a pasted box above its bottom + ground_margin
// are removed. Returns how many were pasted. Draws only from `rng`; nothing when the database is empty.
std::size_t paste_small_objects(Scene& scene, const SmallObjectDatabase& database, const SmallObjectParams& params, Rng& rng);

// Whether a box is of person or cyclist size by `params`.
bool is_small_object(const Box3D& box, const SmallObjectParams& params);

}  // namespace psa::augment
