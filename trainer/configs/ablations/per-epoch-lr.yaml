# Ablation on top of psa-sc.yaml: the reference script's learning-rate stepping (once per epoch, digest §11.7).
optim:
  schedule: per_epoch
