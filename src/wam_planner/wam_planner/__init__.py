"""Optimal joint trajectories with the end-effector held on a surface: Newton's method on the
discretized constrained variational problem, then constraint-preserving interpolation (thesis
ch. 2).
"""
