# psa-finetune for the synthetic experiment on this 2-core machine (scripts/experiment_synthetic.sh): layer on
# top of finetune.yaml. Small batches and point caps; the backbone variant still comes from the checkpoint.
model:
  variant: tiny                 # only for --pretrained none; pretrain with the same variant for a fair comparison
data:
  train_sequences: []           # every sequence of the fine-tuning dataset
  max_points: 20000
train:
  epochs: 20
  batch_size: 4
  checkpoint_every: 0
