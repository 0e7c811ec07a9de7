// psa-train: self-supervised pretraining (SegContrast / DepthContrast / PSA-SC / PSA-DC / sc-delta) of a MinkUNet on
// a dataset with its psa-cluster and psa-fitboxes caches, into a run folder with the resolved config, a JSONL log,
// checkpoints and the exported backbone (docs/training.md).
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>

#include "psa/common/cli.hpp"
#include "psa/common/error.hpp"
#include "psa/common/log.hpp"
#include "psa/trainer/distributed/data_parallel.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/trainer/runtime.hpp"
#include "psa/trainer/train/pretrain_config.hpp"
#include "psa/trainer/train/pretrain_loop.hpp"
#include "psa/trainer/train/run_directory.hpp"

namespace {

std::atomic<bool> g_stop_requested{false};

// The first SIGINT/SIGTERM (Ctrl-C, Slurm's pre-emption notice) lets the current step finish and checkpoints; a
// second one kills as usual.
void request_stop(int signal_number) {
  g_stop_requested.store(true);
  std::signal(signal_number, SIG_DFL);
}

}  // namespace

int main(int argc, char** argv) {
  psa::trainer::keep_freed_memory_for_reuse();
  CLI::App app{"Self-supervised pretraining of a MinkUNet (SC, DC, PSA-SC, PSA-DC, sc-delta); docs/training.md", "psa-train"};
  psa::cli::CommonOptions common;
  psa::cli::add_common_options(app, common, /*with_config=*/true, /*with_jobs=*/false);
  std::string dataset, clusters, boxes, out, device, init_from;
  int threads = -1;
  bool resume = false, skip_bad = false, help_params = false;
  std::int64_t stop_after = 0;
  app.add_option("--dataset", dataset, "Dataset folder, point file or frame list");
  app.add_option("--clusters", clusters, "Cluster cache folder (psa-cluster --out)");
  app.add_option("--boxes", boxes, "Box cache folder (psa-fitboxes --out)");
  app.add_option("-o,--out", out, "Run folder: config.yaml, log.jsonl, checkpoints/, backbone.pt");
  app.add_flag("--resume", resume, "Continue the run in --out from its newest checkpoint (or start it if it has none)");
  app.add_flag("--skip-bad", skip_bad, "Skip frames with missing, corrupt or stale caches and count them (data.skip_bad)");
  app.add_option("--device", device, "cpu | cuda | cuda:N (run.device)");
  app.add_option("--threads", threads, "Torch intra-op threads, 0 = every CPU (run.threads)");
  app.add_option("--init-from", init_from,
                 "Start from the model state of a psa-train checkpoint or run folder; optimiser, schedule and data start afresh (run.init_from)");
  app.add_flag("--help-params", help_params, "Print every configuration key with its resolved value and exit");
  app.add_option("--stop-after", stop_after, "Stop with a checkpoint once this many steps are done (tests, time-boxed jobs)");
  psa::trainer::DistributedOptions distributed;
  psa::trainer::add_distributed_options(app, distributed);

  return psa::cli::run(app, argc, argv, common, [&]() -> int {
    psa::config::Tree tree = common.config_tree();
    if (!device.empty()) tree.set("run.device", device, "--device");
    if (threads >= 0) tree.set("run.threads", std::to_string(threads), "--threads");
    if (skip_bad) tree.set("data.skip_bad", "true", "--skip-bad");
    if (!init_from.empty()) tree.set("run.init_from", init_from, "--init-from");
    const auto config = psa::trainer::train::resolve_pretrain_config(tree);
    if (help_params) {
      std::fputs(config.describe().c_str(), stdout);
      return 0;
    }
    for (const auto& [name, value] : {std::pair{"--dataset", &dataset}, {"--clusters", &clusters}, {"--boxes", &boxes}, {"--out", &out}})
      if (value->empty()) throw psa::UsageError(std::string(name) + " is required");

    // Data parallelism (docs/distributed.md): world size 1 unless the options or torchrun/Slurm say otherwise; rank 0
    // alone writes the run folder, the others read it (to resume).
    psa::trainer::DataParallel data_parallel(psa::trainer::resolve_distributed_options(distributed));
    psa::trainer::train::RunDirectory run(out, {resume, data_parallel.is_writer()});
    psa::trainer::train::PretrainHooks hooks;
    hooks.model_ready = [&](psa::trainer::PretrainModelImpl& model) { data_parallel.model_ready(model, model.trainable_parameters()); };
    hooks.before_backward = [&] { data_parallel.before_backward(); };
    hooks.after_backward = [&] { data_parallel.after_backward(); };
    psa::trainer::train::PretrainRunOptions options;
    options.resume = resume;
    options.quiet = common.quiet;
    options.stop_after_steps = stop_after;
    options.stop_requested = &g_stop_requested;
    std::signal(SIGINT, request_stop);
    std::signal(SIGTERM, request_stop);
    psa::log::info("psa-train: " + config.method + ", backbone " + config.backbone + " (" + config.model.backbone.describe() +
                   "), lpa " + config.lpa + ", box_reg " + config.box_reg + ", device " + config.run.device);
    const auto result = psa::trainer::train::run_pretraining(config, {dataset, clusters, boxes}, run, data_parallel.collectives(),
                                                             options, hooks);
    char line[256];
    std::snprintf(line, sizeof line, "psa-train: %lld/%lld steps, %.2f steps/s, last loss %.4f, %lld frames skipped",
                  static_cast<long long>(result.steps), static_cast<long long>(result.total_steps), result.steps_per_second,
                  result.last_loss, static_cast<long long>(result.skipped_frames));
    if (!common.quiet && data_parallel.is_writer()) std::fprintf(stderr, "%s\n", line);
    if (result.finished) {
      if (!common.quiet && data_parallel.is_writer()) std::fprintf(stderr, "psa-train: backbone exported to %s\n", result.backbone.c_str());
      return 0;
    }
    if (g_stop_requested.load()) {
      std::fprintf(stderr, "psa-train: interrupted at step %lld; checkpoint written, continue with --resume\n",
                   static_cast<long long>(result.steps));
      return 1;
    }
    return 0;  // --stop-after: a checkpoint to resume from, by request
  });
}
