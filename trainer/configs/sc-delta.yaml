# "SC + delta scale/rot" baseline (PSA-SSL pretext_heads/reg_heads.py): SegContrast with heads regressing the
# heading change and length ratio between the two views of each cluster.
method: sc-delta
backbone: reference
optim:
  lr: 0.12               # peak lr of the PSA-SSL pretraining configs
  momentum: 0.9
  nesterov: true
  weight_decay: 0.0001   # on every parameter, BN included (as the reference)
  eta_min_ratio: 0.001   # cosine to lr/1000
  schedule: per_iteration  # per_epoch = the reference script, which steps the cosine once per epoch
  grad_clip: 10
  epochs: 200            # main runs (30 for the sensitivity studies)
  batch_size: 16         # per rank: 16 x 2 GPUs = 32 as the paper
run:
  seed: 0
  checkpoint_every: 1000
  keep_checkpoints: 3
  workers: 4
