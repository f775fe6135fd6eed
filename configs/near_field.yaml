# A near-field stereo camera beside the default one (#19): a close-range pair of the RealSense
# D405 kind (640x480, 18 mm baseline, best range 7-50 cm) on the chassis front, 0.15 m above
# the wall, pitched 60 deg, looking at the wall just ahead of the seal's leading edge. Each of
# its frames is aligned to the map before it is fused, and what its rays pass over bounds the
# cells below them (the map's `censored` layer). The front camera keeps mapping the wall.
#
# What it gives, measured (README "Cameras" and "Status"): in the band it sees, on a 2 mm
# map, 0.16-0.33 mm of local height error against 0.45 mm from the front camera alone. But the
# seal's ring (0.36-0.40 m from its centre) lies mostly outside that band (about 0.26 m wide,
# straight ahead), so the ring features and the physics still read the front camera's cells:
# on this 5 mm map the ring's accuracy does not change, and on a 2 mm map (what the band is
# fine enough for) the shipped model, learnt on 5 mm maps, is out of its domain (the session
# warns) and the physics on the map does worse than at 5 mm (sensor study: R^2 0.35 against
# 0.83). This is not the default for that reason; the cheapest set-up that meets the
# prediction targets the study could meet is configs/wide_baseline.yaml. Rendering the near
# camera costs about 80 ms a frame on one core (tools/bench_mapping.py); the session's whole
# frame step with both cameras, 127 ms at the median (tools/bench_session.py).
#   travmap run configs/near_field.yaml

georeference:
  crs: "EPSG:32632"                     # UTM zone 32N
  origin_m: [410000.0, 5478000.0, 240.0]
  wall_normal_azimuth_deg: 180.0        # the wall faces south
  wall_inclination_deg: 90.0            # vertical

cameras:
  - name: front                         # the default camera: maps the wall, registers keyframes
  - name: near
    width_px: 640
    height_px: 480
    vertical_fov_deg: 58.0
    baseline_m: 0.018
    mount_position_m: [0.45, 0.0, 0.15]
    pitch_deg: 60.0
    min_depth_m: 0.07
    max_depth_m: 0.5
    frame_rate_hz: 4.0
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

map:
  resolution_m: 0.005
  size_m: [2.0, 3.0]
  origin_m: [-1.0, -0.5]

sim:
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
  run_name: near_field
