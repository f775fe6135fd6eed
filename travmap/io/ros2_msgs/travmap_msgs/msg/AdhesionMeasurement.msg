# The robot's adhesion sensors (input to travmap's tracker).
# Chamber pressures are the vacuum below ambient (Pa); wheel loads and the downforce F_z
# in N; (x_f_m, y_f_m) the point of F_z in the body frame (m); s_a the measured S_A (eq. 1);
# pump_flow_m3_s the total leak the pumps draw (m^3/s; NaN when the robot has no flow meter).

std_msgs/Header header
float64[] u_chamber_pa
float64[] wheel_loads_n
float64 fz_n
float64 x_f_m
float64 y_f_m
float64 s_a
float64 pump_flow_m3_s
