# Beam-pattern augmentation in the paper's mixed (PolarMix-variant) mode, for `psa-augment --config` or the
# trainer's config under the `beam.` prefix (docs/augment.md lists every key).
beam:
  mode: mixed
  sensors: [v32, v64, o64]
  probabilities: [0.6, 0.2, 0.2]
  mixed_sectors: 5
  mixed_sector_min_deg: 10
  mixed_sector_max_deg: 90
