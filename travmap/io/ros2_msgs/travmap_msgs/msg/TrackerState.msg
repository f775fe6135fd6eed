# The adhesion tracker after an adhesion measurement. S_A is the adhesion score of
# Schmidt & Berns (eq. 1): 0 = full margin, 1 = drop-off. NaN where a value is unknown.

std_msgs/Header header

# filtered S_A under the seal and its standard deviation
float64 s_a
float64 sigma

# class probabilities: safe (S_A <= 0.25), risky, drop-off (S_A > 0.99)
float64 p_safe
float64 p_risky
float64 p_dropoff

# the measurement, the map's prior and its prediction at the pose
float64 measured_s_a
float64 prior_s_a
float64 predicted_s_a

# the advisory in force and why
string advisory
string reason

# the smoothed position, map frame M (m)
float64 x_m
float64 y_m

# the wall's latent sub-grid roughness Sq_sub as the seal has felt it: median (m) and
# the standard deviation of ln Sq_sub; the largest P(drop-off) the physics predicts on
# the route ahead with it
float64 sq_sub_median_m
float64 sq_sub_sigma_ln
float64 physics_p_dropoff_max

# online calibration: the half-width of the adapted (ACI) interval, NaN before its warm-up,
# and whether the shift alarm (a test martingale on the residuals) is raised
float64 aci_half_width
bool shift_alarm
