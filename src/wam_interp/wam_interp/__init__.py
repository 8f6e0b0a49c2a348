"""C2 orientation interpolation on SO(3) and S2 by rolling and wrapping (thesis ch. 3)."""
