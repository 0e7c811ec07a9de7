// psa-augment: preview of what the trainer sees. Builds the scene of one frame (points, cluster cache, box
// cache), samples the two views (beam-pattern re-rendering on one, the view pipeline on both) and writes a range
// image and a bird's-eye view with boxes for the original and both views, plus a JSON summary on stdout
// (docs/augment.md).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>


#include "psa/augment/pipeline.hpp"
#include "psa/augment/preview.hpp"
#include "psa/augment/scene_from_caches.hpp"
#include "psa/augment/two_view.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/data/frame.hpp"

namespace fs = std::filesystem;
using namespace psa;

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
    const auto scene = augment::scene_from_caches(ref, clusters, boxes, dropped);
    augment::Rng rng(augment::frame_seed(seed, ref.id));
    augment::SmallObjectDatabase database;
    if (params.small_objects.enabled) database.add(scene, params.small_objects);
    const auto views = augment::sample_two_views(scene, pipeline, params, rng, &database);
    const augment::PreviewParams preview;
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
      augment::write_range_png(out / (std::string(name) + "_range.png"), *view, preview);
      augment::write_bev_png(out / (std::string(name) + "_bev.png"), *view, preview);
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
