#include "psa/trainer/seg/finetune_config.hpp"

#include "psa/trainer/minkunet.hpp"

namespace psa::trainer::seg {

config::Params FinetuneConfig::params() {
  config::Params p;
  p.add_choice("model.variant", &model_variant, minkunet_variant_names(),
               "backbone when --pretrained none (with a checkpoint its stored variant is used)");
  p.add_choice("data.learning_map", &learning_map, {"auto", "semantickitti", "nuscenes", "waymo"},
               "class table; auto = from the frame format");
  p.add("data.train_sequences", &train_sequences, "sequences fine-tuned on ([] = every frame)");
  p.add("data.voxel_size", &data.voxel.voxel_size, "voxel edge, metres (reference: 0.1)");
  p.add_choice("data.voxel_rounding", &voxel_rounding, {"nearest", "floor"}, "xyz / voxel_size -> integer");
  p.add("data.max_points", &data.max_points, "points sampled per training frame (reference: 80000; 0 = all)");
  p.add("data.augment.enabled", &data.augment.enabled, "train-time flips, rotation, scaling");
  p.add("data.augment.flip_x_probability", &data.augment.flip_x_probability, "y -> -y probability (0.5)");
  p.add("data.augment.flip_y_probability", &data.augment.flip_y_probability, "x -> -x probability (0.5)");
  p.add("data.augment.max_rotation_deg", &data.augment.max_rotation_deg, "rotation about z, +-degrees (45)");
  p.add("data.augment.scale_min", &data.augment.scale_min, "smallest scaling factor (0.95)");
  p.add("data.augment.scale_max", &data.augment.scale_max, "largest scaling factor (1.05)");
  p.add("split.interval", &split_interval, "labelled-frame interval; 0 = from dataset and --labels-percent");
  p.add("loss.cross_entropy_weight", &loss.cross_entropy_weight, "CE weight (reference: 1)");
  p.add("loss.lovasz_weight", &loss.lovasz_weight, "Lovasz-softmax weight (reference: 1)");
  p.add("train.epochs", &train.epochs, "passes over the labelled split (1 %: 100, 5 %: 50)");
  p.add("train.batch_size", &train.batch_size, "frames per step (reference: 16)");
  p.add("train.max_steps", &train.max_steps, "stop after this many steps; 0 = epochs x steps per epoch");
  p.add("train.lr", &train.sgd.lr, "peak learning rate (reference: 0.24)");
  p.add("train.momentum", &train.sgd.momentum, "SGD momentum (0.9)");
  p.add("train.nesterov", &train.sgd.nesterov, "Nesterov momentum (true)");
  p.add("train.weight_decay", &train.sgd.weight_decay, "L2 weight decay (1e-4)");
  p.add("train.eta_min_ratio", &train.eta_min_ratio, "cosine floor as a share of lr (1e-5)");
  p.add("train.grad_clip", &train.grad_clip, "max gradient L2 norm (10; <= 0 off)");
  p.add("train.seed", &train.seed, "data order, sampling, augmentation and head initialisation");
  p.add("train.checkpoint_every", &train.checkpoint_every, "steps between checkpoints; 0 = every epoch end");
  p.add("train.keep_checkpoints", &train.keep_checkpoints, "step checkpoints kept besides last.ckpt");
  p.add("train.log_every", &train.log_every, "steps between log.jsonl lines");
  return p;
}

}  // namespace psa::trainer::seg
