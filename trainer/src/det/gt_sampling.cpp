#include "psa/trainer/det/gt_sampling.hpp"

#include <algorithm>

#include "psa/common/box_overlap.hpp"

namespace psa::trainer::det {

void GtDatabase::add_frame(const PointCloud& cloud, const std::vector<data::GtBox>& boxes, const std::vector<std::string>& classes, int min_points) {
  for (const data::GtBox& g : boxes) {
    if (std::find(classes.begin(), classes.end(), g.name) == classes.end()) continue;
    GtDatabaseObject o;
    o.box = g;
    for (std::size_t i = 0; i < cloud.size(); ++i)
      if (g.box.contains(cloud.x[i], cloud.y[i], cloud.z[i])) o.points.push_back(cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i]);
    if (static_cast<int>(o.points.size()) < min_points) continue;
    by_class_[g.name].push_back(std::move(o));
  }
}

const std::vector<GtDatabaseObject>& GtDatabase::objects(const std::string& cls) const {
  static const std::vector<GtDatabaseObject> none;
  const auto it = by_class_.find(cls);
  return it == by_class_.end() ? none : it->second;
}

std::size_t GtDatabase::size() const {
  std::size_t n = 0;
  for (const auto& [cls, objects] : by_class_) n += objects.size();
  return n;
}

std::size_t paste_gt_objects(PointCloud& cloud, std::vector<data::GtBox>& boxes, const GtDatabase& database, const GtSamplingParams& params,
                             augment::Rng& rng) {
  if (!params.enabled) return 0;
  std::vector<const GtDatabaseObject*> pasted;
  for (const auto& [cls, wanted] : params.per_class) {
    const auto& pool = database.objects(cls);
    for (int k = 0; k < wanted && !pool.empty(); ++k) {
      const GtDatabaseObject& candidate = pool[rng.below(pool.size())];
      bool collides = false;
      for (const data::GtBox& b : boxes) collides = collides || bev_intersection_area(b.box, candidate.box.box) > 0;
      for (const GtDatabaseObject* p : pasted) collides = collides || bev_intersection_area(p->box.box, candidate.box.box) > 0;
      if (!collides) pasted.push_back(&candidate);
    }
  }
  if (pasted.empty()) return 0;
  // The scene's own points inside a pasted box would mix two objects (or an object and a wall): drop them.
  PointCloud kept;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    bool inside = false;
    for (const GtDatabaseObject* p : pasted) inside = inside || p->box.box.contains(cloud.x[i], cloud.y[i], cloud.z[i]);
    if (!inside) kept.push_back(cloud.x[i], cloud.y[i], cloud.z[i], cloud.intensity[i]);
  }
  for (const GtDatabaseObject* p : pasted) {
    for (std::size_t i = 0; i < p->points.size(); ++i) kept.push_back(p->points.x[i], p->points.y[i], p->points.z[i], p->points.intensity[i]);
    boxes.push_back(p->box);
  }
  cloud = std::move(kept);
  return pasted.size();
}

}  // namespace psa::trainer::det
