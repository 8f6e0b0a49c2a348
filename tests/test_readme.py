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


def _readme_tables():
    import importlib.util

    path = README.parent / "scripts" / "readme_tables.py"
    spec = importlib.util.spec_from_file_location("readme_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_parameter_tables_are_current():
    tables = _readme_tables()
    assert tables.section(README.read_text(), "parameters") == tables.parameter_tables(), (
        "README parameter tables are out of date: run python scripts/readme_tables.py --write"
    )


def test_node_graph_is_current():
    tables = _readme_tables()
    assert tables.section(README.read_text(), "node-graph") == tables.graph_table(
        tables.read_graph()
    ), "README node graph is out of date: run python scripts/readme_tables.py --write"


def test_no_merge_conflict_markers():
    """No tracked text file keeps a merge conflict (one README once did)."""
    root = Path(__file__).resolve().parents[1]
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=root, capture_output=True, text=True, check=True
    ).stdout.split()
    markers = ("<<<<<<< ", ">>>>>>> ", "=======\n")
    found = []
    for name in tracked:
        path = root / name
        if path.suffix in {".png", ".npz"} or not path.is_file():
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(True), 1):
            if line.startswith(markers):
                found.append(f"{name}:{number}")
    assert not found, f"merge conflict markers at {found}"
