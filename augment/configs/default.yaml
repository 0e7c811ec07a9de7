# The reference view-augmentation order of the PSA-SSL pretraining loader (prepare_data_pretrain), one view at a time.
# Reorder, tune (any parameter of the op) or disable (enabled: false) steps; `probability` applies a step with
# that chance. docs/augment.md lists every op and key.
view_augmentations:
  - {op: cuboid_crop, min_fraction: 0.5, max_fraction: 1.0, min_aspect: 0.75, max_tries: 100,
     min_points: 20000, min_cluster_points: 1}
  - {op: world_flip, probability_x: 0.5, probability_y: 0.5}
  - {op: world_rotation, max_angle_rad: 0.7853981633974483}
  - {op: world_scaling, low: 0.95, high: 1.05}
  - {op: local_translation, max_offset_m: 0.3}
  - {op: local_rotation, max_angle_rad: 0.7853981633974483}
  - {op: local_scaling, low: 0.95, high: 1.05}
  - {op: drop_cuboids, max_cuboids: 5, continue_probability: 0.7, min_fraction: 0.1, max_fraction: 0.15}
  - {op: wrap_headings}
  - {op: drop_sparse_boxes, max_points: 20}
