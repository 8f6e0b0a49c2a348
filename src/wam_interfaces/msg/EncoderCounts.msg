# Raw motor position counters, as the ServoToGo card latches them (appendix C, §4.5.1).
std_msgs/Header header
uint64 cycle                 # control cycle index k of this sample (lockstep handshake)
int32[] counts               # one per motor M1..M4, raw counter value in [0, 2^counter_bits)
uint8 counter_bits           # width of the hardware counter; counts wrap modulo 2^counter_bits
uint32 counts_per_revolution # encoder counts per motor revolution
