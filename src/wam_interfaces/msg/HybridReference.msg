# The hybrid controller's reference in one control cycle (controller_node publishes one per
# torque command, for recording and plotting: desired vs actual from any bag).
std_msgs/Header header        # stamp t_k of the state the command answers; frame wam_base
uint64 cycle                  # control cycle k (as in JointTorqueCommand)
bool active                   # a goal is being executed (false: holding the pose)
bool in_contact               # the goal is a contact goal (its desired wrench applies)
float64[] positions           # q_d (rad), one per joint J1..J4
float64[] velocities          # q̇_d (rad/s)
float64[] accelerations       # q̈_d (rad/s^2)
geometry_msgs/Wrench wrench   # desired wrench the surface exerts on the probe, moment about the
                              # tip (wam_tip), base axes (N, N*m); zero in free motion
