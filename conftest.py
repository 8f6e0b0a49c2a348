"""Settings for every test of the workspace (src/*/test and tests/).

Property tests (hypothesis) draw the same examples on every run (``derandomize``): the suite
is deterministic, so a red CI run is a defect that reproduces, never the luck of the draw.
"""

from hypothesis import settings

settings.register_profile("workspace", derandomize=True, print_blob=True)
settings.load_profile("workspace")
