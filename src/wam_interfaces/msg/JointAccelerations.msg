# Joint accelerations (the time derivative of sensor_msgs/JointState's velocity).
# One entry per joint, in the order of name; SI units (rad/s^2 for revolute joints).
std_msgs/Header header
string[] name
float64[] acceleration
