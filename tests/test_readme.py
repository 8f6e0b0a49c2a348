"""The README's service snippet runs as printed, against a running interp_node."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_service_snippet_runs(start_node, namespace):
    start_node("wam_interp", "interp_node")
    text = README.read_text()
    snippet = re.search(r"### Calling a service from a script\n\n```python\n(.*?)```", text, re.S)
    assert snippet, "README lost its service snippet"
    result = subprocess.run(
        # rclpy.init() reads sys.argv: the snippet's node joins the test's namespace
        [sys.executable, "-c", snippet.group(1), "--ros-args", "-r", f"__ns:={namespace}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("True ok geometry_msgs.msg.Quaternion(")
