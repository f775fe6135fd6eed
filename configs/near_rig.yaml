# The seal-wide near-field rig (#19): three close-range stereo pairs of the RealSense D405 kind
# side by side on the chassis front (travmap.config.presets.near_field_rig: 0.26 m apart, each
# 0.15 m above the wall, pitched 60 deg, 2 Hz), so that every part of the seal ring of a pose
# ahead is seen by a near camera before the seal gets there. One pair (configs/near_field.yaml)
# sees a band about 0.26-0.37 m wide and leaves the ring's sides to the front camera; the three
# see 0.9 m. The front camera keeps mapping the wall for the planner. All cameras fuse into one
# 2 mm map; each near frame is aligned to it first, and what its rays pass over bounds the
# cells below (the `censored` layer).
#
# What it gives, measured (README "Cameras"): as the ring features see it (each seal ring
# levelled, tools/near_band.py --rig --rings), 0.35 mm RMS on a normed C1 wall against 0.55 mm
# with one pair and 0.65 mm from the front camera alone, on the same 2 mm map; 0.67 mm on C2,
# 1.9 mm on C3, where the chassis rocks on the rough wall. The shipped model learnt on 5 mm maps,
# so on this map its prediction is out of its domain (the session warns), and the physics on this
# map is not yet better than on the default 5 mm one (sensor study, README "Status"). The
# session's frame step with four cameras is 226 / 296 ms at p50 / p90 on one core.
#   travmap run configs/near_rig.yaml

georeference:
  crs: "EPSG:32632"                     # UTM zone 32N
  origin_m: [410000.0, 5478000.0, 240.0]
  wall_normal_azimuth_deg: 180.0        # the wall faces south
  wall_inclination_deg: 90.0            # vertical

cameras:
  - name: front                         # the default camera: maps the wall, registers keyframes
  - name: near_left
    width_px: 640
    height_px: 480
    vertical_fov_deg: 58.0
    baseline_m: 0.018
    mount_position_m: [0.45, 0.26, 0.15]
    pitch_deg: 60.0
    min_depth_m: 0.07
    max_depth_m: 0.5
    frame_rate_hz: 2.0
    disparity_noise_px: 0.1
    align_to_map: true
    occlusion_bound: true
    cell_sigma_floor_m: 0.00025
    # its SGBM path (sim.record_stereo, or an infra pair), measured by
    # tools/calibrate_sgbm.py --config configs/near_field.yaml --camera near --floor-resolution-m 0.002
    sgbm_subpixel_correction_px: [0.129, 0.247, 0.291, 0.272, 0.234, 0.192, 0.147, 0.100,
                                  0.052, -0.004, -0.056, -0.101, -0.118, -0.062, -0.014, 0.025]
    sgbm_correlated_pixels: 133.0       # px sharing one matching error
    sgbm_repeating_sigma_m: 0.00029     # of a 2 mm cell's error, what repeats over frames
  - name: near
    width_px: 640
    height_px: 480
    vertical_fov_deg: 58.0
    baseline_m: 0.018
    mount_position_m: [0.45, 0.0, 0.15]
    pitch_deg: 60.0
    min_depth_m: 0.07
    max_depth_m: 0.5
    frame_rate_hz: 2.0
    disparity_noise_px: 0.1
    align_to_map: true
    occlusion_bound: true
    cell_sigma_floor_m: 0.00025
    sgbm_subpixel_correction_px: [0.129, 0.247, 0.291, 0.272, 0.234, 0.192, 0.147, 0.100,
                                  0.052, -0.004, -0.056, -0.101, -0.118, -0.062, -0.014, 0.025]
    sgbm_correlated_pixels: 133.0       # px sharing one matching error
    sgbm_repeating_sigma_m: 0.00029     # of a 2 mm cell's error, what repeats over frames
  - name: near_right
    width_px: 640
    height_px: 480
    vertical_fov_deg: 58.0
    baseline_m: 0.018
    mount_position_m: [0.45, -0.26, 0.15]
    pitch_deg: 60.0
    min_depth_m: 0.07
    max_depth_m: 0.5
    frame_rate_hz: 2.0
    disparity_noise_px: 0.1
    align_to_map: true
    occlusion_bound: true
    cell_sigma_floor_m: 0.00025
    sgbm_subpixel_correction_px: [0.129, 0.247, 0.291, 0.272, 0.234, 0.192, 0.147, 0.100,
                                  0.052, -0.004, -0.056, -0.101, -0.118, -0.062, -0.014, 0.025]
    sgbm_correlated_pixels: 133.0       # px sharing one matching error
    sgbm_repeating_sigma_m: 0.00029     # of a 2 mm cell's error, what repeats over frames

map:
  resolution_m: 0.002
  frame_inclinometer: true              # each frame's tilt from the inclinometer: on rough walls
                                        # the chassis rocks between keyframes (C3 rings 1.9 -> 1.5 mm)
  size_m: [2.0, 3.0]
  origin_m: [-1.0, -0.5]

features:
  stride_cells: 10                      # a 2 cm grid on the 2 mm map, as the default's on 5 mm

sim:
  render_resolution_m: 0.001            # the truth's resolution: as fine as the near cameras see
  wall:
    family: realistic
    roughness_class: C1
    seed: 7
    size_m: [2.0, 3.0]
    origin_m: [-1.0, -0.5]
    resolution_m: 0.001

mission:
  kind: waypoints
  speed_m_s: 0.05
  waypoints_m: [[0.0, 0.4], [0.0, 1.9]]

model:
  path: data/models/default.skops
  confidence_level: 0.9

session:
  output_dir: runs
  run_name: near_rig
