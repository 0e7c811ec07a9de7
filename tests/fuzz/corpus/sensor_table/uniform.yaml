sensors:
  - name: tiny
    short: t4
    description: four beams spread uniformly
    channels: 4
    fov_up_deg: 2
    fov_down_deg: -10
    columns: 8
    min_range_m: 0.5
    max_range_m: 50
    height_m: 1.7
    self_occlusion:
      - {azimuth_deg: [170, -170], below_deg: -5}
