// psa-plot-log: PNG curves from a psa-train (or psa-finetune) log.jsonl: losses, learning rate and per-step timings
// by default, or any numeric keys given with --keys (docs/training.md).
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/viz/plot/line_plot.hpp"
#include "psa/viz/plot/training_log.hpp"

namespace fs = std::filesystem;

namespace {

std::vector<std::string> split_keys(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string key; std::getline(ss, key, ',');)
    if (!key.empty()) out.push_back(key);
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Loss, learning-rate and timing curves (PNG) from a training log.jsonl", "psa-plot-log"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, false, false);
  std::string log_path, out_dir, keys_text, name = "curves";
  double smoothing = 0;
  bool log_y = false;
  int width = 960, height = 540;
  app.add_option("log", log_path, "log.jsonl of a run (RUN_DIR/log.jsonl)")->required();
  app.add_option("-o,--out", out_dir, "Folder for the PNGs (default: the log's folder)");
  app.add_option("--keys", keys_text, "Comma-separated numeric keys for one plot named --name (default: loss.png, lr.png, timing.png)");
  app.add_option("--name", name, "File name (without .png) of the --keys plot");
  app.add_option("--smooth", smoothing, "Exponential moving average weight in [0, 1), 0 = raw");
  app.add_flag("--log-y", log_y, "Logarithmic y axis");
  app.add_option("--width", width, "Image width, px");
  app.add_option("--height", height, "Image height, px");
  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    const psa::viz::TrainingLog log = psa::viz::read_training_log(log_path);
    if (log.rows() == 0) throw psa::Error("the log has no records", {log_path, ""});
    const fs::path dir = out_dir.empty() ? fs::path(log_path).parent_path() : fs::path(out_dir);

    struct PlotSpec {
      std::string file, title;
      std::vector<std::string> keys;
      bool required;  // --keys: every key must exist; defaults: absent keys are left out
    };
    std::vector<PlotSpec> plots;
    if (!keys_text.empty()) {
      plots.push_back({name, name, split_keys(keys_text), true});
    } else {
      plots.push_back({"loss", "losses", {"loss", "loss_contrastive", "loss_box", "loss_delta", "loss_ce", "loss_lovasz"}, false});
      plots.push_back({"lr", "learning rate", {"lr"}, false});
      plots.push_back({"timing", "ms per step", {"ms_data", "ms_forward", "ms_backward", "ms_step"}, false});
    }
    for (const auto& plot : plots) {
      std::vector<psa::viz::LineSeries> series;
      for (const auto& key : plot.keys) {
        if (!log.has(key)) {
          if (plot.required) throw psa::UsageError("the log has no numeric key '" + key + "'; it has: " + join(log.keys()), {log_path, ""});
          continue;
        }
        series.push_back(psa::viz::smooth_series({key, log.step, log.columns.at(key)}, smoothing));
      }
      if (series.empty()) continue;
      psa::viz::LinePlotParams params;
      params.width = width;
      params.height = height;
      params.title = plot.title;
      params.log_y = log_y;
      const fs::path file = dir / (plot.file + ".png");
      psa::viz::write_png(file, psa::viz::render_line_plot(series, params));
      if (!common.quiet) std::fprintf(stderr, "psa-plot-log: wrote %s (%zu series, %zu steps)\n", file.c_str(), series.size(), log.rows());
    }
    return 0;
  });
}
