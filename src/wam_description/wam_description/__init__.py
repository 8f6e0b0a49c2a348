"""The 4-DOF Barrett WAM model (URDF from the reference numbers) and its Pinocchio
kinematics/dynamics API, shared by every package.
"""
