# An advisory of the travmap session to the robot, published when it changes.
# Positions in the map frame M (x along the wall, y up the wall), m.

std_msgs/Header header

# none, slow_down, stop, evade or look
string kind

# why, in words (the class, the probability or the margin that decided it)
string reason

# the robot's smoothed position when the advisory was issued (m)
float64 x_m
float64 y_m
