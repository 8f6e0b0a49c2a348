"""Example clients of the wam_interp services (installed with the package)."""
