# A short PSA-SC pretraining for scripts/demo.sh on the default synthetic dataset (2 sequences x 20 v64 frames):
# the paper's method and losses on a small backbone for a few steps, sized to finish within the demo's 15 minutes on
# 2 cores (docs/training.md has the measured time). Not meant to produce a useful backbone.
method: psa-sc
backbone: tiny
lpa: single
box_reg: on
model:
  queue_size: 4096        # the reference 65536 would stay mostly random keys in a run this short
data:
  max_voxels: 10000       # per view (reference 20000): halves the step time
optim:
  lr: 0.12
  batch_size: 4
  max_steps: 30           # 3 epochs of the 40-frame dataset
run:
  seed: 0
  checkpoint_every: 10
  keep_checkpoints: 2
  workers: 1
