# psa-finetune, the paper's semantic-segmentation fine-tuning (docs/finetune.md).
# The backbone variant comes from the --pretrained checkpoint; model.variant only applies to --pretrained none.
model:
  variant: reference            # MinkUNet of the paper (21.7 M parameters)
data:
  learning_map: auto            # semantickitti | nuscenes | waymo, auto = from the frame format
  train_sequences: [0, 1, 2, 3, 4, 5, 6, 7, 9, 10]   # SemanticKITTI train; 08 is val
  voxel_size: 0.1               # metres
  voxel_rounding: nearest
  max_points: 80000             # points sampled per training frame
  augment:
    enabled: true
    flip_x_probability: 0.5
    flip_y_probability: 0.5
    max_rotation_deg: 45
    scale_min: 0.95
    scale_max: 1.05
split:
  interval: 0                   # 0 = every 100th frame for 1 %, every 20th for 5 % (Waymo 15th / 3rd)
loss:
  cross_entropy_weight: 1
  lovasz_weight: 1
train:
  epochs: 100                   # 1 %: 100 epochs; use 50 for 5 %
  batch_size: 16                # 8 per GPU x 2
  lr: 0.24
  momentum: 0.9
  nesterov: true
  weight_decay: 0.0001
  eta_min_ratio: 0.00001        # per-iteration cosine, floor 1e-5
  grad_clip: 10
  seed: 0
  checkpoint_every: 0           # at every epoch end
  keep_checkpoints: 2
  log_every: 1
