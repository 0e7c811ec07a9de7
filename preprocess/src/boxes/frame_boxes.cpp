#include "psa/common/cache/cluster_cache.hpp"
#include "psa/preprocess/boxes/frame_boxes.hpp"

#include <chrono>
#include <cmath>

#include "psa/common/error.hpp"
#include "psa/common/stopwatch.hpp"

namespace psa::preprocess {
namespace {
}  // namespace

void FrameBoxesParams::validate() const {
  fit.validate();
  filters.validate();
  ground.validate();
}

std::vector<std::pair<std::string, config::Params>> bind_params(FrameBoxesParams& p) {
  config::Params ground;
  ground.add("neighbours", &p.ground.neighbours, "ground points averaged for the local ground height");
  std::vector<std::pair<std::string, config::Params>> out;
  out.emplace_back("fit.", bind_params(p.fit));
  out.emplace_back("filters.", bind_params(p.filters));
  out.emplace_back("ground.", std::move(ground));
  return out;
}

std::string FrameBoxesParams::canonical_text() {
  std::string text = "filter_preset: " + filter_preset + "\n";
  for (auto& [prefix, params] : bind_params(*this)) text += "# " + prefix + "\n" + params.to_yaml();
  return text;
}

FrameBoxer::FrameBoxer(const FrameBoxesParams& params) : params_(params), fitter_(params.fit) {
  params_.validate();
}

FrameBoxes FrameBoxer::run(const PointCloud& cloud, std::span<const std::int32_t> labels) {
  check_per_point_size(labels.size(), cloud.size(), "labels");
  FrameBoxes out;
  auto t0 = std::chrono::steady_clock::now();

  // Counting sort of the points with finite coordinates by cluster id (intensity plays no part here).
  auto finite_xyz = [&](std::size_t i) {
    return std::isfinite(cloud.x[i]) && std::isfinite(cloud.y[i]) && std::isfinite(cloud.z[i]);
  };
  std::int32_t clusters = 0;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < cache::kGroundLabel)
      throw Error("label " + std::to_string(labels[i]) + " of point " + std::to_string(i) +
                  " is not -2 (ground), -1 (noise) or a cluster id");
    clusters = std::max(clusters, labels[i] + 1);
  }
  std::vector<std::uint32_t> start(static_cast<std::size_t>(clusters) + 1, 0), order;
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] >= 0 && finite_xyz(i)) ++start[labels[i] + 1];
  for (std::int32_t c = 0; c < clusters; ++c) start[c + 1] += start[c];
  order.resize(start.back());
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < labels.size(); ++i)
      if (labels[i] >= 0 && finite_xyz(i)) order[fill[labels[i]]++] = static_cast<std::uint32_t>(i);
  }
  out.ms_group = ms_since(t0);

  t0 = std::chrono::steady_clock::now();
  const bool need_ground = params_.filters.use_ground || params_.fit.z_range == "ground";
  std::optional<LocalGround> ground;
  if (need_ground) {
    ground.emplace(cloud, labels, params_.ground);
    out.ground_points = ground->size();
  }
  out.ms_ground = ms_since(t0);

  out.records.reserve(static_cast<std::size_t>(clusters));
  out.ground_z.reserve(static_cast<std::size_t>(clusters));
  for (std::int32_t c = 0; c < clusters; ++c) {
    const std::span<const std::uint32_t> idx(order.data() + start[c], start[c + 1] - start[c]);
    box_cluster(cloud, idx, c, ground ? &*ground : nullptr, out);
  }
  return out;
}

void FrameBoxer::box_cluster(const PointCloud& cloud, std::span<const std::uint32_t> idx, std::int32_t cluster, const LocalGround* ground,
                             FrameBoxes& out, std::optional<std::optional<double>> known_ground_z) {
  cache::BoxRecord rec;
  rec.cluster = cluster;
  rec.points = idx.size();
  rec.method = fit_method_name(fitter_.method());
  auto t1 = std::chrono::steady_clock::now();
  ClusterStats stats = measure_cluster(cloud, idx);
  if (known_ground_z) {
    stats.ground_z = *known_ground_z;
  } else if (ground && !idx.empty()) {
    stats.ground_z = ground->height_near(stats.lowest_x, stats.lowest_y, stats.lowest_z);
  }
  auto t2 = std::chrono::steady_clock::now();
  if (!idx.empty()) rec.box = fitter_.fit(cloud, idx, stats.ground_z);
  auto t3 = std::chrono::steady_clock::now();
  FilterVerdict verdict = apply_cluster_filters(stats, rec.box, params_.filters);
  rec.tag = std::move(verdict.tag);
  rec.reason = std::move(verdict.reason);
  out.ms_filter += std::chrono::duration<double, std::milli>(t2 - t1 + (std::chrono::steady_clock::now() - t3)).count();
  out.ms_fit += std::chrono::duration<double, std::milli>(t3 - t2).count();
  if (rec.accepted()) ++out.accepted;
  ++out.tag_counts[rec.tag];
  out.records.push_back(std::move(rec));
  out.ground_z.push_back(stats.ground_z);
}

cache::BoxRecord FrameBoxer::box_points(const PointCloud& points, std::int32_t cluster, std::optional<double> ground_z) {
  std::vector<std::uint32_t> all(points.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint32_t>(i);
  FrameBoxes one;
  box_cluster(points, all, cluster, nullptr, one, ground_z);
  return std::move(one.records.front());
}

}  // namespace psa::preprocess
