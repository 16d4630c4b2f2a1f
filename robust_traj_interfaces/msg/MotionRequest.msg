# The fields of a PlanMotion request, as a message (see PlanMotion.srv for their meaning).
string plant
string[] parameter_names
float64[] parameter_values
string[] uncertain_parameters
float64 start_position
float64 goal_position
float64 duration
float64 beta
float64 gamma
float64 max_input
float64 sample_period
bool smooth
string sway_measure
string method
bool shortest
