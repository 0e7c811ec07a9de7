# Ablation on top of psa-sc.yaml: LiDAR pattern augmentation only (SC + LPA), no box-regression head.
box_reg: off
