# Motor current command, as written to the ServoToGo DACs driving the amplifiers.
std_msgs/Header header
uint64 cycle                 # control cycle k this command answers (lockstep handshake)
float64[] currents           # A, one per motor M1..M4
