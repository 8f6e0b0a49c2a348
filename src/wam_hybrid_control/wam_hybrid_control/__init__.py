"""Joint-space hybrid motion/force controller at 1 kHz (thesis ch. 4)."""
