"""Type stubs of the extension module (see shoal/__init__.py and docs/python.md)."""

from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

class ScenarioError(ValueError):
    """A scenario that does not parse or is invalid."""

    field: Optional[str]
    line: Optional[int]
    column: Optional[int]

class Scenario:
    """A scenario: fleet, graph, gains, vehicle model, disturbances, claims."""

    @property
    def name(self) -> str: ...
    @property
    def followers(self) -> list[str]: ...
    @property
    def leaders(self) -> list[str]: ...
    @property
    def horizon(self) -> float: ...
    @property
    def dt(self) -> float: ...
    def to_toml(self) -> str: ...
    def check(self) -> list[dict[str, Any]]:
        """The conditions `shoal check` prints: dicts with `source`, `text`, `holds`."""

class Run:
    """A finished run."""

    def __getitem__(self, name: str) -> npt.NDArray[np.float64]: ...
    def __contains__(self, name: str) -> bool: ...
    def __len__(self) -> int: ...
    @property
    def time(self) -> npt.NDArray[np.float64]: ...
    @property
    def columns(self) -> list[str]: ...
    @property
    def summary(self) -> dict[str, Any]: ...
    @property
    def claims(self) -> list[dict[str, Any]]: ...
    def to_pandas(self) -> Any:
        """The columns as a pandas DataFrame indexed by time."""

def paper() -> Scenario: ...
def load(path: Union[str, Path]) -> Scenario: ...
def from_toml(text: str) -> Scenario: ...
def run(
    scenario: Scenario,
    horizon: Optional[float] = None,
    record_every: Optional[float] = None,
    progress: bool = False,
) -> Run: ...
