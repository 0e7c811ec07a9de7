# Ablation on top of psa-sc.yaml: mixed beam patterns (sectors of other sensors pasted in) instead of one sensor.
lpa: mixed
