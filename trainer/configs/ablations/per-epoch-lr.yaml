# Ablation on top of psa-sc.yaml: the reference script's learning-rate stepping (once per epoch).
optim:
  schedule: per_epoch
