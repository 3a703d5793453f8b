"""One run of the comparison (:class:`ComparedRun`): where it came from, what ran, its
figures; the type the document, the table and the plots share."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from piezo_openloop.io import RunData

from .figures import RunFigures


@dataclass
class ComparedRun:
    """One run of the comparison: where it came from, what ran, its figures."""

    path: str
    run: RunData
    label: str
    chain: dict[str, str]
    figures: RunFigures

    @property
    def legend(self) -> str:
        return f"{Path(self.path).name} ({self.label})" if self.label else Path(self.path).name
