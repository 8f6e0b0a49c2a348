"""The bootstrap explains a missing tool in one line instead of failing obscurely."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

BOOTSTRAP = Path(__file__).resolve().parents[1] / "scripts" / "bootstrap"


def run_with_only(tools: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in tools:
        (bin_dir / tool).symlink_to(shutil.which(tool))
    return subprocess.run(
        [shutil.which("bash"), str(BOOTSTRAP)],
        env={"PATH": str(bin_dir), "HOME": os.environ.get("HOME", "/tmp")},
        capture_output=True,
        text=True,
        timeout=60,
    )


@pytest.mark.parametrize(
    ("present", "missing"),
    [
        (["dirname"], "cmake"),
        (["dirname", "cmake"], "cc"),
        (["dirname", "cmake", "cc", "c++"], "git"),
    ],
)
def test_missing_build_tool_gives_one_line_hint(tmp_path, present, missing):
    result = run_with_only(present, tmp_path)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert f"'{missing}' not found" in lines[0]
    assert "install" in lines[0]
    assert "Traceback" not in result.stderr
