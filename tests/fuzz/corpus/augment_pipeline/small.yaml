view_augmentations:
  - {op: world_flip, probability_x: 0.5, probability_y: 0.5}
  - {op: world_rotation, enabled: false}
  - {op: cuboid_crop, min_points: 20, probability: 0.3}
