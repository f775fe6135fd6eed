# The sensor study's answer (tools/sensor_study.py, README "Status"): the cheapest camera set-up
# that meets the in-mission MSE and R^2 targets through the physics on the map is the paper's
# 480x360 camera with half its depth noise. sigma_z = z^2 sigma_d / (f b): a 0.24 m baseline
# (twice the default) halves it, as a sigma_d of 0.1 px would. On six fresh realistic walls
# (709 poses ahead): S_A MSE 0.014, R^2 0.85 against 0.015 / 0.83 with the default camera, at
# the same cost (480x360 renders and fuses alike). No set-up meets the drop-off targets.
# The default wall and mission otherwise, a 5 mm map (what the shipped model learnt on):
#   travmap run configs/wide_baseline.yaml

georeference:
  crs: "EPSG:32632"                     # UTM zone 32N
  origin_m: [410000.0, 5478000.0, 240.0]
  wall_normal_azimuth_deg: 180.0        # the wall faces south
  wall_inclination_deg: 90.0            # vertical

camera:
  baseline_m: 0.24
  sgbm_num_disparities: 160             # a stereo pair's matcher must reach the nearest wall:
                                        # 2x the baseline, 2x the disparities (80 -> 160 px)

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
  run_name: wide_baseline
