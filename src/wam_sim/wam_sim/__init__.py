"""1 kHz physics simulator of the 4-DOF WAM in contact, with motor-level I/O: the default robot of
the suite.
"""
