// psa-view: bird's-eye PNGs of frames with their clusters, fitted boxes (rejected ones marked) and GT boxes,
// for tuning the clustering by eye (docs/boxes.md).
#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "psa/common/cache/box_cache.hpp"
#include "psa/common/cache/cluster_cache.hpp"
#include "psa/common/cache/freshness.hpp"
#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/data/boxes_json.hpp"
#include "psa/data/dataset.hpp"
#include "psa/data/frame.hpp"
#include "psa/data/gt_boxes.hpp"
#include "psa/preprocess/boxes/box_eval.hpp"
#include "psa/viz/bev_view.hpp"

namespace fs = std::filesystem;
using namespace psa;

namespace {

// A cache argument is a folder of <frame id>.<ext> caches or, for a single frame, the cache file itself.
fs::path cache_for(const std::string& arg, const data::FrameRef& ref, cache::CacheKind kind, bool single) {
  if (single && fs::is_regular_file(arg)) return arg;
  return data::cache_path(arg, ref.id, cache::extension_of(kind));
}

std::pair<double, double> parse_centre(const std::string& text) {
  std::istringstream in(text);
  double x = 0, y = 0;
  char comma = 0;
  if (!(in >> x >> comma >> y) || comma != ',' || !in.eof())
    throw UsageError("--centre expects X,Y in metres, got '" + text + "'");
  return {x, y};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Bird's-eye PNG of frames with clusters, boxes and GT boxes (docs/boxes.md)", "psa-view"};
  cli::CommonOptions common;
  cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);
  std::string dataset, clusters, boxes, gt = "auto", out, format_name = "auto", centre;
  std::vector<std::string> frame_ids;
  viz::BevViewParams view;
  bool hide_rejected = false;
  app.add_option("dataset", dataset, "Dataset folder or point file")->required();
  app.add_option("--frame", frame_ids, "Frame id(s) to draw (default: every frame of the dataset)");
  app.add_option("--clusters", clusters, "Cluster cache folder (or, for one frame, the .clu file); "
                                         "without it every point is drawn as noise");
  app.add_option("--boxes", boxes, "Box cache folder (or, for one frame, the .box file)");
  app.add_option("--gt", gt, "GT boxes: auto (beside the frame: boxes/*.json, <name>.boxes.json or KITTI label_2 + calib), none, or a .json file for one frame");
  app.add_option("-o,--out", out, "PNG file (one frame) or folder (OUT/<frame id>.png)")->required();
  app.add_option("--format", format_name, "Frame format: " + data::frame_format_choices());
  app.add_option("--range", view.range_m, "Half-width of the view, m (default 40)");
  app.add_option("--resolution", view.pixels_per_metre, "Pixels per metre (default 10)");
  app.add_option("--centre", centre, "View centre X,Y in metres (default 0,0)");
  app.add_option("--point-radius", view.point_radius_px, "Point radius in pixels, 0 = single pixels (default 1)");
  app.add_flag("--hide-rejected", hide_rejected, "Do not draw the boxes of rejected clusters");

  return cli::run(app, argc, argv, common, [&]() -> int {
    if (!centre.empty()) std::tie(view.centre_x, view.centre_y) = parse_centre(centre);
    view.draw_rejected = !hide_rejected;
    view.validate();
    data::DiscoveryParams dp;
    dp.format = data::parse_frame_format(format_name);
    auto frames = data::discover_frames(dataset, dp);
    if (!frame_ids.empty()) {
      std::set<std::string> wanted(frame_ids.begin(), frame_ids.end());
      std::vector<data::FrameRef> selected;
      for (const auto& f : frames)
        if (wanted.erase(f.id)) selected.push_back(f);
      if (!wanted.empty()) throw UsageError("frame '" + *wanted.begin() + "' is not a frame of the dataset", {dataset, ""});
      frames = std::move(selected);
    }
    if (frames.empty()) throw Error("no frames to draw", {dataset, ""});
    const bool single = frames.size() == 1;
    const bool out_is_file = fs::path(out).extension() == ".png";
    if (!single && out_is_file)
      throw UsageError(std::to_string(frames.size()) + " frames but --out is one PNG file: give a folder or --frame");
    if (!single && gt != "auto" && gt != "none")
      throw UsageError("--gt FILE needs a single frame; use auto or none for several");

    for (const auto& ref : frames) {
      const data::Frame frame = data::read_frame(ref);
      std::vector<std::int32_t> labels;
      if (!clusters.empty()) {
        const fs::path file = cache_for(clusters, ref, cache::CacheKind::cluster, single);
        auto cc = cache::read_cluster_cache(file);
        cache::check_point_count(cc.header, frame.cloud.size(), file);
        labels = std::move(cc.labels);
      }
      std::vector<cache::BoxRecord> records;
      if (!boxes.empty()) {
        const fs::path file = cache_for(boxes, ref, cache::CacheKind::box, single);
        auto bc = cache::read_box_cache(file);
        cache::check_point_count(bc.header, frame.cloud.size(), file);
        records = std::move(bc.boxes);
      }
      std::vector<data::GtBox> gt_boxes;
      if (gt == "auto") {
        if (const auto source = data::find_gt_boxes(ref)) gt_boxes = data::read_gt_boxes(*source);
      } else if (gt != "none") {
        gt_boxes = data::read_boxes_json(gt);
      }
      viz::BevViewParams v = view;
      v.title = ref.id.empty() ? ref.points.filename().string() : ref.id;
      const auto image = viz::render_bev(frame.cloud, labels, records, gt_boxes, v);
      const fs::path target = out_is_file ? fs::path(out) : data::cache_path(out, ref.id, ".png");
      viz::write_png(target, image);
      log::info("wrote " + target.string() + " (" + std::to_string(image.width) + "x" +
                std::to_string(image.height) + ")");
    }
    return 0;
  });
}
