# The downstream face of a dam with a 15 deg overhang (inclination 105 deg): gravity
# pulls the robot off the wall, so downforce margins are small. Smooth formwork concrete.

georeference:
  crs: "EPSG:32632"
  origin_m: [452100.0, 5270300.0, 812.0]
  wall_normal_azimuth_deg: 135.0
  wall_inclination_deg: 105.0

sim:
  wall:
    family: realistic
    roughness_class: C0
    seed: 3

session:
  run_name: dam-overhang
