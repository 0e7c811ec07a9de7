// psa-inspect: prints and verifies per-frame cluster and box caches (docs/formats.md), optionally against
// their source frame, and exports cluster labels as an .i32 file. The work is psa/data/cache_inspect.hpp's.
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/data/cache_inspect.hpp"
#include "psa/data/frame_format.hpp"

using psa::data::InspectOptions;
using psa::data::VerifyOptions;

int main(int argc, char** argv) {
  CLI::App app{"Prints and verifies psa cluster and box caches; exports cluster labels as int32 per point; "
               "--verify checks a whole dataset's caches (docs/distributed.md).",
               "psa-inspect"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/false, /*with_jobs=*/false);
  InspectOptions opt;
  VerifyOptions verify;
  app.add_option("CACHE", opt.caches, "Cluster (.clu) or box (.box) cache files");
  app.add_flag("--json", opt.json_output, "Print JSON instead of text (an array when several caches are given)");
  app.add_flag("--list", opt.list, "Text output: one line per cluster or box");
  app.add_option("--frame", opt.frame, "Verify each cache against this source frame (identity and point count)")
      ->check(CLI::ExistingFile);
  app.add_option("--labels-i32", opt.labels_i32,
                 "Write the cluster cache's labels as little-endian int32 per point to this file ('-' = stdout)");
  const std::string vg = "Dataset verification";
  app.add_option("--verify", verify.dataset,
                 "Check every frame of this dataset (folder or frame list) for a present, fresh, intact cache; exit 1 if any is not")
      ->group(vg);
  app.add_option("--clusters", verify.clusters_dir, "--verify: cluster cache folder (CACHE_DIR/<frame id>.clu)")->group(vg);
  app.add_option("--boxes", verify.boxes_dir, "--verify: box cache folder (CACHE_DIR/<frame id>.box); with --clusters also checks each box cache's cluster dependency")->group(vg);
  app.add_option("--format", verify.format, "--verify: frame format for discovery: " + psa::data::frame_format_choices())->group(vg);
  app.add_option("--cluster-params-hash", verify.cluster_params_hash,
                 "--verify: expected params hash of the cluster caches (params_hash of psa-cluster --summary); default: the hash most caches carry")
      ->group(vg);
  app.add_option("--box-params-hash", verify.box_params_hash, "--verify: expected params hash of the box caches (psa-fitboxes --summary)")->group(vg);
  app.add_option("--missing-list", verify.missing_list,
                 "--verify: write the ids of frames with a missing, stale or corrupt cache here, one per line (psa-cluster --frames FILE)")
      ->group(vg);
  return psa::cli::run(app, argc, argv, common, [&] {
    if (!verify.dataset.empty()) {
      if (!opt.caches.empty()) throw psa::UsageError("--verify checks a dataset; give no CACHE files with it");
      if (opt.list || !opt.frame.empty() || !opt.labels_i32.empty())
        throw psa::UsageError("--list, --frame and --labels-i32 inspect single caches; they do not combine with --verify");
      verify.json_output = opt.json_output;
      return psa::data::verify_dataset_caches(verify);
    }
    if (!verify.clusters_dir.empty() || !verify.boxes_dir.empty() || !verify.missing_list.empty() || !verify.cluster_params_hash.empty() ||
        !verify.box_params_hash.empty())
      throw psa::UsageError("--clusters, --boxes, --missing-list and the params hashes belong to --verify DATASET");
    if (opt.caches.empty()) throw psa::UsageError("give CACHE files to inspect, or --verify DATASET");
    return psa::data::inspect_caches(opt);
  });
}
