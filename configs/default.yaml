# travmap default: a simulated vertical concrete wall, the shipped adhesion model.
# Every key not given here takes its default: `travmap config show configs/default.yaml`
# prints the full effective config, `travmap config reference` documents every key.

georeference:
  crs: "EPSG:32632"                     # UTM zone 32N
  origin_m: [410000.0, 5478000.0, 240.0]
  wall_normal_azimuth_deg: 180.0        # the wall faces south
  wall_inclination_deg: 90.0            # vertical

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

mission:                                # the route the robot drives (map frame, m)
  kind: waypoints
  speed_m_s: 0.05
  waypoints_m: [[0.0, 0.4], [0.0, 1.9]]

model:
  path: data/models/default.skops
  confidence_level: 0.9

session:
  output_dir: runs
  run_name: default
