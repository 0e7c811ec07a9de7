// psa-augment: preview of what the trainer sees. Builds the scene of one frame (points, cluster cache, box
// cache), samples the two views (beam-pattern re-rendering on one, the view pipeline on both) and writes a range
// image and a bird's-eye view with boxes for the original and both views, plus a JSON summary on stdout
// (docs/augment.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "psa/augment/pipeline.hpp"
#include "psa/augment/two_view.hpp"
#include "psa/common/atomic_file.hpp"
#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/data/frame.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

struct PreviewParams {
  int range_rows = 64;           // range image rows over the elevation span below
  int range_columns = 1024;      // range image columns over 360 degrees
  double elevation_up_deg = 12;  // top of the range image, degrees (covers v32's +10.67)
  double elevation_down_deg = -32;  // bottom, degrees (covers v32's -30.67)
  int row_scale = 4;             // each range row drawn this many pixels tall
  double bev_half_extent_m = 40;  // BEV shows [-e, e] in x and y, metres
  double bev_resolution_m = 0.08;  // metres per BEV pixel
  double max_range_m = 80;       // range mapped to the end of the colour scale, metres
};

cv::Scalar cluster_colour(std::int32_t id) {
  // A fixed hash to a bright hue, so one cluster keeps its colour across the three views.
  const std::uint32_t h = static_cast<std::uint32_t>(id) * 2654435761u;
  return {static_cast<double>(64 + (h & 0xbf)), static_cast<double>(64 + ((h >> 8) & 0xbf)),
          static_cast<double>(64 + ((h >> 16) & 0xbf))};
}

void write_png(const fs::path& path, const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", image, bytes)) throw Error("PNG encoding failed", {path.string(), ""});
  write_file_atomic(path, bytes.data(), bytes.size());
}

cv::Mat range_image(const augment::Scene& s, const PreviewParams& p) {
  cv::Mat ranges(p.range_rows, p.range_columns, CV_32F, cv::Scalar(0));
  cv::Mat ids(p.range_rows, p.range_columns, CV_32S, cv::Scalar(augment::kNoCluster));
  const double span = p.elevation_up_deg - p.elevation_down_deg;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double x = s.cloud.x[i], y = s.cloud.y[i], z = s.cloud.z[i];
    const double d = std::sqrt(x * x + y * y + z * z);
    if (d <= 0) continue;
    const double el = std::asin(z / d) * 180 / std::numbers::pi;
    const int row = static_cast<int>(std::floor((p.elevation_up_deg - el) / span * p.range_rows));
    // Straight ahead in the middle, as the range images of the paper's figures.
    const double az = std::atan2(y, x);
    const int col = static_cast<int>(std::floor((0.5 - az / (2 * std::numbers::pi)) * p.range_columns)) % p.range_columns;
    if (row < 0 || row >= p.range_rows || col < 0) continue;
    float& cell = ranges.at<float>(row, col);
    if (cell == 0 || d < cell) {
      cell = static_cast<float>(d);
      ids.at<std::int32_t>(row, col) = s.cluster[i];
    }
  }
  cv::Mat grey(p.range_rows, p.range_columns, CV_8U, cv::Scalar(0));
  for (int r = 0; r < p.range_rows; ++r)
    for (int c = 0; c < p.range_columns; ++c) {
      const float d = ranges.at<float>(r, c);
      if (d > 0) grey.at<unsigned char>(r, c) = static_cast<unsigned char>(255 - std::min(d / p.max_range_m, 1.0) * 205);
    }
  cv::Mat colour;
  cv::applyColorMap(grey, colour, cv::COLORMAP_VIRIDIS);
  for (int r = 0; r < p.range_rows; ++r)
    for (int c = 0; c < p.range_columns; ++c) {
      if (ranges.at<float>(r, c) == 0) colour.at<cv::Vec3b>(r, c) = {0, 0, 0};
      const auto id = ids.at<std::int32_t>(r, c);
      if (id >= 0) {
        const auto k = cluster_colour(id);
        colour.at<cv::Vec3b>(r, c) = {static_cast<unsigned char>(k[0]), static_cast<unsigned char>(k[1]),
                                      static_cast<unsigned char>(k[2])};
      }
    }
  cv::Mat tall;
  cv::resize(colour, tall, cv::Size(p.range_columns, p.range_rows * p.row_scale), 0, 0, cv::INTER_NEAREST);
  return tall;
}

cv::Mat bev_image(const augment::Scene& s, const PreviewParams& p) {
  const int size = static_cast<int>(2 * p.bev_half_extent_m / p.bev_resolution_m);
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(20, 20, 20));
  // +x up, +y left: the usual vehicle-frame view.
  const auto to_pixel = [&](double x, double y) {
    return cv::Point(static_cast<int>((p.bev_half_extent_m - y) / p.bev_resolution_m),
                     static_cast<int>((p.bev_half_extent_m - x) / p.bev_resolution_m));
  };
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto px = to_pixel(s.cloud.x[i], s.cloud.y[i]);
    if (px.x < 0 || px.y < 0 || px.x >= size || px.y >= size) continue;
    const auto id = s.cluster[i];
    const cv::Scalar k = id >= 0 ? cluster_colour(id) : cv::Scalar(150, 150, 150);
    img.at<cv::Vec3b>(px) = {static_cast<unsigned char>(k[0]), static_cast<unsigned char>(k[1]),
                             static_cast<unsigned char>(k[2])};
  }
  for (const auto& b : s.boxes) {
    const auto corners = b.box.bev_corners();
    std::vector<cv::Point> poly;
    for (const auto& c : corners) poly.push_back(to_pixel(c[0], c[1]));
    cv::polylines(img, poly, true, cluster_colour(b.cluster), 1, cv::LINE_AA);
    // Heading tick from the centre to the front edge.
    const auto centre = to_pixel(b.box.cx, b.box.cy);
    const auto front = to_pixel(b.box.cx + std::cos(b.box.yaw) * b.box.l / 2, b.box.cy + std::sin(b.box.yaw) * b.box.l / 2);
    cv::line(img, centre, front, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  cv::circle(img, to_pixel(0, 0), 3, cv::Scalar(0, 0, 255), cv::FILLED);
  return img;
}

augment::Scene load_scene(const data::FrameRef& ref, const std::string& clusters_path, const std::string& boxes_path,
                          std::size_t& dropped_nonfinite) {
  const auto frame = data::read_frame(ref);
  const ErrorContext ctx{ref.points.string(), frame.id};
  std::vector<std::int32_t> labels(frame.cloud.size(), augment::kNoCluster);
  std::vector<augment::SceneBox> boxes;
  if (!clusters_path.empty()) {
    auto cache = cache::read_cluster_cache(clusters_path);
    if (cache.labels.size() != frame.cloud.size())
      throw Error("cluster cache has " + std::to_string(cache.labels.size()) + " labels, frame has " +
                      std::to_string(frame.cloud.size()) + " points",
                  {clusters_path, frame.id});
    labels = std::move(cache.labels);
  }
  if (!boxes_path.empty()) {
    for (const auto& r : cache::read_box_cache(boxes_path).boxes)
      if (r.accepted()) boxes.push_back({r.cluster, r.box});
  }
  // NaN/Inf points carry no geometry: drop them here, where the frame's indices no longer matter.
  PointCloud cloud;
  std::vector<std::int32_t> kept_labels;
  for (std::size_t i = 0; i < frame.cloud.size(); ++i) {
    if (!frame.cloud.is_finite(i)) {
      ++dropped_nonfinite;
      continue;
    }
    cloud.push_back(frame.cloud.x[i], frame.cloud.y[i], frame.cloud.z[i], frame.cloud.intensity[i]);
    kept_labels.push_back(labels[i]);
  }
  // Boxes of clusters with no (finite) points are not the scene's: drop them with a note rather than fail.
  std::vector<char> has_points;
  for (const auto id : kept_labels)
    if (id >= 0) {
      if (static_cast<std::size_t>(id) >= has_points.size()) has_points.resize(static_cast<std::size_t>(id) + 1, 0);
      has_points[static_cast<std::size_t>(id)] = 1;
    }
  std::erase_if(boxes, [&](const augment::SceneBox& b) {
    const bool empty = static_cast<std::size_t>(b.cluster) >= has_points.size() || !has_points[static_cast<std::size_t>(b.cluster)];
    if (empty) log::warn("box of cluster " + std::to_string(b.cluster) + " has no points; skipped");
    return empty;
  });
  return augment::make_scene(std::move(cloud), kept_labels, std::move(boxes), ctx);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Preview of the augmented views the trainer sees: range images and BEVs as PNG (docs/augment.md)",
               "psa-augment"};
  cli::CommonOptions common;
  cli::add_common_options(app, common, true, false);
  std::string frame_path, format = "auto", clusters, boxes, out_dir, pipeline_file, frame_id;
  std::uint64_t seed = 0;
  bool no_beam = false, small_objects = false;
  app.add_option("frame", frame_path, "Point file (any format read_frame knows)")->required();
  app.add_option("-o,--out", out_dir, "Folder for the PNGs")->required();
  app.add_option("--format", format, "Frame format: " + data::frame_format_choices());
  app.add_option("--clusters", clusters, "Cluster cache of the frame (.clu); without it no point is in a cluster");
  app.add_option("--boxes", boxes, "Box cache of the frame; accepted boxes become the scene's boxes");
  app.add_option("--pipeline", pipeline_file, "View pipeline YAML (default: the reference, configs/default.yaml)");
  app.add_option("--seed", seed, "Base seed; the views depend on (seed, frame id) only");
  app.add_option("--frame-id", frame_id, "Frame id mixed into the seed (default: the file name)");
  app.add_flag("--no-beam", no_beam, "Skip the beam-pattern augmentation");
  app.add_flag("--small-objects", small_objects,
               "Paste person/cyclist-sized objects before the views; the database is this frame's own (psa-train builds "
               "it from the training frames); keys small_object_sampling.*");
  return cli::run(app, argc, argv, common, [&]() -> int {
    augment::TwoViewParams params;
    params.beam_augmentation = !no_beam;
    const auto tree = common.config_tree();
    auto keys = params.beam.bind();
    auto small_keys = params.small_objects.bind();
    config::Params::check_unknown(tree, {{"beam.", &keys}, {"small_object_sampling.", &small_keys}});
    keys.apply(tree, "beam.");
    small_keys.apply(tree, "small_object_sampling.");
    params.small_objects.enabled = params.small_objects.enabled || small_objects;
    params.beam.validate();
    params.small_objects.validate();
    const auto pipeline = pipeline_file.empty() ? augment::ViewPipeline::reference()
                                                : augment::ViewPipeline::from_file(pipeline_file);
    data::FrameRef ref;
    ref.points = frame_path;
    ref.format = data::parse_frame_format(format);
    ref.id = frame_id.empty() ? fs::path(frame_path).filename().string() : frame_id;
    std::size_t dropped = 0;
    const auto scene = load_scene(ref, clusters, boxes, dropped);
    augment::Rng rng(augment::frame_seed(seed, ref.id));
    augment::SmallObjectDatabase database;
    if (params.small_objects.enabled) database.add(scene, params.small_objects);
    const auto views = augment::sample_two_views(scene, pipeline, params, rng, &database);
    const PreviewParams preview;
    const fs::path out(out_dir);
    nlohmann::json summary;
    summary["frame"] = frame_path;
    summary["frame_id"] = ref.id;
    summary["seed"] = seed;
    summary["nonfinite_dropped"] = dropped;
    summary["beam_view"] = views.beam_view == 0 ? "query" : views.beam_view == 1 ? "key" : "none";
    summary["beam_sensor"] = views.beam_sensor;
    summary["common_clusters"] = views.common_clusters.size();
    summary["small_object_database"] = database.size();
    summary["pasted_objects"] = views.pasted_objects;
    const std::pair<const char*, const augment::Scene*> named[] = {
        {"original", &scene}, {"query", &views.query}, {"key", &views.key}};
    for (const auto& [name, view] : named) {
      write_png(out / (std::string(name) + "_range.png"), range_image(*view, preview));
      write_png(out / (std::string(name) + "_bev.png"), bev_image(*view, preview));
      // Person/cyclist-sized boxes with more than 20 points, the pretraining loader's min_box_points.
      const auto counts = augment::box_point_counts(*view);
      std::size_t small = 0;
      for (std::size_t b = 0; b < view->boxes.size(); ++b) small += augment::is_small_object(view->boxes[b].box, params.small_objects) && counts[b] > 20;
      summary["views"][name] = {{"points", view->size()}, {"boxes", view->boxes.size()}, {"small_boxes", small}};
    }
    std::cout << summary.dump(2) << "\n";
    return 0;
  });
}
