# The sway of a plant at one instant, every measure with its unit.
std_msgs/Header header          # stamp: simulation time of the sample
string[] names                  # e.g. "physical", "paper" (crane), "tip" (beam), "deflection" (joint)
float64[] values
string[] units                  # e.g. "m", "rad"
float64 actuated_position       # the actuated coordinate at the same instant
