"""Counting and reporting rejected external input (requests, goals, messages, parameters).

Every node validates what it receives; a rejected input is logged with its reason and
counted here, and the counts are reported on ``/diagnostics``
(``diagnostic_msgs/DiagnosticArray``) so a user can see them with standard tools.
"""

from __future__ import annotations

from collections import Counter


class InputError(ValueError):
    """An external input failed validation; the message names the field and the problem."""


class RejectionCounter:
    """Per-reason counts of rejected inputs of one node."""

    def __init__(self) -> None:
        self._counts: Counter[str] = Counter()

    def count(self, kind: str) -> int:
        """Record one rejection of input ``kind``; return that kind's new total."""
        self._counts[kind] += 1
        return self._counts[kind]

    @property
    def total(self) -> int:
        return sum(self._counts.values())

    def as_dict(self) -> dict[str, int]:
        return dict(self._counts)

    def diagnostic_values(self) -> list[tuple[str, str]]:
        """(key, value) pairs for a ``diagnostic_msgs/DiagnosticStatus``."""
        pairs = [("rejected_total", str(self.total))]
        pairs += [(f"rejected.{k}", str(v)) for k, v in sorted(self._counts.items())]
        return pairs
