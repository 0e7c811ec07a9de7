#pragma once
// GT-box sampling (SECOND's and OpenPCDet's "gt_sampling" augmentation): a database of the labelled objects of the
// training frames (each box with the points inside it), from which every training sample gets extra objects pasted
// in where they collide with nothing; the scene's own points inside a pasted box are removed first. It multiplies
// the objects a detector sees per step, which matters most for the rare classes. Built from the training split
// only, so no test object leaks into training.
#include <map>
#include <string>
#include <vector>

#include "psa/augment/random.hpp"
#include "psa/common/point_cloud.hpp"
#include "psa/data/boxes_json.hpp"

namespace psa::trainer::det {

struct GtSamplingParams {
  bool enabled = true;                                   // off: no database is built, nothing is pasted
  std::map<std::string, int> per_class = {{"Car", 15}, {"Pedestrian", 10}, {"Cyclist", 10}};  // pasted per sample at most
  int min_points = 5;                                    // objects with fewer points never enter the database
};

struct GtDatabaseObject {
  data::GtBox box;    // LiDAR frame of its source frame, name = class
  PointCloud points;  // the source frame's points inside the box
};

class GtDatabase {
 public:
  // Adds the objects of one frame whose class is in `classes` and that hold at least min_points points.
  void add_frame(const PointCloud& cloud, const std::vector<data::GtBox>& boxes, const std::vector<std::string>& classes, int min_points);
  const std::vector<GtDatabaseObject>& objects(const std::string& cls) const;
  std::size_t size() const;

 private:
  std::map<std::string, std::vector<GtDatabaseObject>> by_class_;
};

// Pastes up to params.per_class objects of each class into (cloud, boxes), drawing with `rng`; an object whose BEV
// footprint overlaps any box already there (or pasted before it) is skipped. Returns the number pasted.
std::size_t paste_gt_objects(PointCloud& cloud, std::vector<data::GtBox>& boxes, const GtDatabase& database, const GtSamplingParams& params,
                             augment::Rng& rng);

}  // namespace psa::trainer::det
