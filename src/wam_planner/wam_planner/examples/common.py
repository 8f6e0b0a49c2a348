"""Shared command line and figure handling of the examples (matplotlib, Agg backend)."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt


def output_directory(description: str, argv: list[str] | None) -> Path:
    """Parse ``--output-dir`` (default: the current directory) and create it."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--output-dir", type=Path, default=Path("."), help="where figures go")
    directory = parser.parse_args(argv).output_dir
    directory.mkdir(parents=True, exist_ok=True)
    return directory


def save(figure: plt.Figure, path: Path) -> None:
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    print(f"saved {path}")
