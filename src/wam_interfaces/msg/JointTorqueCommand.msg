# Joint torque command from a controller to the motor driver.
std_msgs/Header header
uint64 cycle                 # control cycle k this command answers
float64[] effort             # N*m, one per joint J1..J4
