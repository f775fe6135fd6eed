# A battered bridge pier: concrete inclined 80 deg from the horizontal (leaning back
# 10 deg), weathered and cracked, facing west, in UTM zone 33N. Wider lawnmower survey.

georeference:
  crs: "EPSG:32633"
  origin_m: [389250.0, 5819400.0, 35.5]
  wall_normal_azimuth_deg: 270.0
  wall_inclination_deg: 80.0

map:
  resolution_m: 0.005
  size_m: [3.0, 4.0]
  origin_m: [-1.5, -0.5]

adhesion:
  wheel_friction: 0.45                  # wet concrete near the waterline
  setpoint_underpressure_pa: 7000.0

sim:
  wall:
    family: realistic
    roughness_class: C2
    seed: 21
    size_m: [3.0, 4.0]
    origin_m: [-1.5, -0.5]

mission:
  kind: lawnmower
  region_m: [-0.9, 0.5, 0.9, 3.0]
  lane_spacing_m: 0.6
  speed_m_s: 0.04

session:
  run_name: bridge-pier
