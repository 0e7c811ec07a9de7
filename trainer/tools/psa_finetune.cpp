// psa-finetune: semantic-segmentation fine-tuning of a (pretrained or fresh) MinkUNet with a Linear head on a
// low-label split (docs/finetune.md).
#include <string>

#include "psa/common/cli.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/trainer/seg/finetune_run.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Fine-tune MinkUNet + Linear head for semantic segmentation on a low-label split (docs/finetune.md).", "psa-finetune"};
  psa::cli::CommonOptions common;
  psa::trainer::seg::FinetuneRunOptions o;
  app.add_option("--dataset", o.dataset, "Labelled dataset (SemanticKITTI layout, nuScenes, Waymo; docs/datasets.md)")->required();
  app.add_option("--pretrained", o.pretrained, "MinkUNet checkpoint (psa-train's backbone.pt, or a torch.save state_dict: docs/interop.md) or 'none' for scratch")->required();
  app.add_option("--labels-percent", o.labels_percent, "Share of labelled frames, (0, 100] (1 and 5 in the paper)");
  app.add_option("--out", o.out, "Run folder (config.yaml, label_split.txt, log.jsonl, checkpoints/, model.pt)")->required();
  app.add_flag("--resume", o.resume, "Continue the run in --out from its newest checkpoint");
  app.add_option("--device", o.device, "cpu, cuda or cuda:N");
  app.add_option("--threads", o.threads, "Compute threads (0 = every CPU available)");
  app.add_flag("--print-config", o.print_config, "Print the resolved configuration and exit");
  psa::trainer::add_distributed_options(app, o.distributed);
  psa::cli::add_common_options(app, common, /*with_config=*/true, /*with_jobs=*/false);

  return psa::cli::run(app, argc, argv, common, [&] {
    o.quiet = common.quiet;
    o.config = common.config_tree();
    psa::trainer::seg::run_finetune_job(o);
    return 0;
  });
}
