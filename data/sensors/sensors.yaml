# LiDAR sensor models shared by psa-synth (rendering) and the beam-pattern augmentation (re-rendering).
# Loaded by psa::data::sensor_table() from the copy compiled into psa_data; docs/synthetic.md explains every field.
#
# Conventions
#   ring 0 is the highest beam; elevations_deg lists the beams top to bottom (strictly decreasing).
#   Without elevations_deg the beams are spread uniformly from fov_up_deg (ring 0) to fov_down_deg (last ring).
#   fov_up_deg / fov_down_deg are the nominal field of view used by the beam-pattern projection
#   (VFoV_max / VFoV_min of the PSA-SSL LiDAR configs); measured beam tables may exceed it slightly.
#   columns is the horizontal resolution W (firings per revolution); column c looks at azimuth 2*pi*(c+0.5)/W,
#   counter-clockwise from +x, so a ring starts just left of straight ahead, as in KITTI's point order.
#   detection_range_m: range at which a 10 % reflective target at normal incidence is still detected
#   (datasheet figure); weaker returns are lost, which is what thins out distant, dark or grazing surfaces.
#   range_noise_m: standard deviation of the range error, clipped to +-3 sigma so ground truth stays exact.
#   dropout: fraction of returns lost at random. intensity.scale: full-scale intensity (KITTI 0-1, others 0-255).
#   self_occlusion: sectors blocked by the ego vehicle (azimuth_deg [from, to], counter-clockwise, may wrap
#   through 180; beams whose elevation is below below_deg, and above the optional above_deg, get no return there).
sensors:
  - name: velodyne-hdl64e
    short: v64
    aliases: [hdl64e, hdl-64e, kitti]
    description: Velodyne HDL-64E S2 as mounted on the KITTI car (the paper's v64)
    channels: 64
    fov_up_deg: 2.0
    fov_down_deg: -24.9
    # Estimated from ../shared/data/real/semkitti_00_00000{0,1,2}.bin: the points are stored ring by ring, a new
    # ring starts where the azimuth wraps from the fourth quadrant back past +x; each value is the median
    # elevation atan2(z, r_xy) of a ring's points, averaged over the three frames (scripts/synth_stats.sh --rings).
    elevations_deg: [2.59, 2.21, 1.96, 1.51, 1.23, 0.81, 0.54, 0.17, -0.19, -0.60, -0.89, -1.23, -1.57, -1.89,
                     -2.17, -2.53, -2.84, -3.25, -3.52, -3.93, -4.23, -4.59, -4.90, -5.18, -5.54, -5.85, -6.14,
                     -6.41, -6.77, -7.14, -7.38, -7.77, -8.40, -8.92, -9.37, -9.76, -10.23, -10.83, -11.33,
                     -11.76, -12.22, -12.64, -13.17, -13.69, -14.25, -14.69, -15.18, -15.55, -16.17, -16.70,
                     -17.26, -17.72, -18.22, -18.64, -19.08, -19.64, -20.13, -20.80, -21.28, -21.70, -22.12,
                     -22.76, -23.21, -23.75]
    columns: 2048
    min_range_m: 2.0
    max_range_m: 120.0
    height_m: 1.73
    frame_rate_hz: 10
    range_noise_m: 0.02
    dropout: 0.01
    detection_range_m: 50.0
    intensity: {scale: 1.0, incidence_exponent: 0.1, noise: 0.04}
    # Gaps that are at the same place in all three real frames: the KITTI car's roof rack, mirrors and body.
    self_occlusion:
      - {azimuth_deg: [-163, -152], below_deg: -14.0}
      - {azimuth_deg: [156, 167], below_deg: -14.0}
      - {azimuth_deg: [-81, -56], below_deg: -15.3, above_deg: -22.4}
      - {azimuth_deg: [-79, -66], below_deg: -22.4}
      - {azimuth_deg: [157, -155], below_deg: -18.4}
      - {azimuth_deg: [127, 140], below_deg: -19.4}
      - {azimuth_deg: [-133, -119], below_deg: -19.9}
      - {azimuth_deg: [-15, 15], below_deg: -20.5}
      - {azimuth_deg: [152, -145], below_deg: -21.0}
      - {azimuth_deg: [-20, 20], below_deg: -22.0}
      - {azimuth_deg: [-38, -25], below_deg: -22.4}
      - {azimuth_deg: [25, 41], below_deg: -22.4}
  - name: velodyne-hdl32e
    short: v32
    aliases: [hdl32e, hdl-32e]
    description: Velodyne HDL-32E with the paper's v32 configuration (uniform 1.33 deg beams)
    channels: 32
    fov_up_deg: 10.67
    fov_down_deg: -30.67
    columns: 2048
    min_range_m: 2.0
    max_range_m: 120.0
    height_m: 1.73
    frame_rate_hz: 10
    range_noise_m: 0.02
    dropout: 0.01
    detection_range_m: 50.0
    intensity: {scale: 1.0, incidence_exponent: 0.1, noise: 0.04}
  - name: ouster-os1-64
    short: o64
    aliases: [os1-64, os1_64]
    description: Ouster OS1-64 with the paper's o64 configuration
    channels: 64
    fov_up_deg: 22.5
    fov_down_deg: -22.5
    columns: 1024
    min_range_m: 1.5
    max_range_m: 120.0
    height_m: 1.73
    frame_rate_hz: 10
    range_noise_m: 0.03
    dropout: 0.01
    detection_range_m: 45.0
    intensity: {scale: 255.0, incidence_exponent: 0.1, noise: 0.04}
  - name: nuscenes-hdl32e
    short: nusc32
    aliases: [nuscenes, nusc]
    description: Velodyne HDL-32E at 20 Hz as mounted on the nuScenes car (LIDAR_TOP)
    channels: 32
    # Checked against ../shared/data/real/nuscenes_*.pcd.bin: median ring elevations run from -30.61 to +10.66
    # in 1.333 deg steps (nuScenes numbers its rings bottom up; this table, like every entry, top down).
    fov_up_deg: 10.67
    fov_down_deg: -30.67
    columns: 1084
    min_range_m: 1.0
    max_range_m: 100.0
    height_m: 1.84
    frame_rate_hz: 20
    range_noise_m: 0.02
    dropout: 0.02
    detection_range_m: 50.0
    intensity: {scale: 255.0, incidence_exponent: 0.1, noise: 0.04}
  - name: ouster-os1-128
    short: o128
    aliases: [os1-128, os1_128]
    description: Ouster OS1-128 (the paper's unused o128 configuration)
    channels: 128
    fov_up_deg: 22.5
    fov_down_deg: -22.5
    columns: 1024
    min_range_m: 1.5
    max_range_m: 120.0
    height_m: 1.73
    frame_rate_hz: 10
    range_noise_m: 0.03
    dropout: 0.01
    detection_range_m: 45.0
    intensity: {scale: 255.0, incidence_exponent: 0.1, noise: 0.04}
