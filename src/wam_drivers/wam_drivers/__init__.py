"""ServoToGo/resolver motor I/O driver with simulated backend, Kalman joint velocity estimator, JR3
force node with gravity compensation and RLS payload calibration (thesis §4.5.1, appendix C).
"""
