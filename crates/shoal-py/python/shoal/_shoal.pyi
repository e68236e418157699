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
    def follower(self, name: str) -> dict[str, Any]:
        """Follower `name`'s eta0, nu0 and its truth and nominal vehicle parameters."""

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

class Controller:
    """One follower's controller, for a plant of your own (the code `shoal run` steps)."""

    def __init__(self, scenario: Scenario, vehicle: str) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def leaders_heard(self) -> list[str]: ...
    @property
    def neighbours_heard(self) -> list[str]: ...
    @property
    def estimate(self) -> npt.NDArray[np.float64]:
        """The (2, 5) estimate [x̂1; x̂2] it broadcasts at the start of its next step."""
    @property
    def last(self) -> Optional[dict[str, Any]]:
        """The last step's tau, tau_cmd, saturated, qhat, xhat1, gamma_norm (None before)."""
    def step(
        self,
        eta: npt.ArrayLike,
        nu: npt.ArrayLike,
        neighbours: Optional[dict[str, npt.ArrayLike]] = None,
        leaders: Optional[dict[str, npt.ArrayLike]] = None,
        dt: Optional[float] = None,
    ) -> npt.NDArray[np.float64]:
        """One step on the measured eta, nu and the messages by sender; returns tau to apply."""

class Leaders:
    """The scenario's virtual leaders."""

    def __init__(self, scenario: Scenario) -> None: ...
    @property
    def names(self) -> list[str]: ...
    def at(self, t: float) -> dict[str, npt.NDArray[np.float64]]:
        """Each leader's (2, 5) state [φ; φ̇] at time t (call at increasing times)."""

class Sweep:
    """A finished sweep: one row per seed, the columns of sweep.csv."""

    def __getitem__(self, name: str) -> Any: ...
    def __contains__(self, name: str) -> bool: ...
    def __len__(self) -> int: ...
    @property
    def columns(self) -> list[str]: ...
    @property
    def summary(self) -> dict[str, Any]: ...
    def to_csv(self) -> str:
        """The table as sweep.csv text."""
    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame indexed by seed."""

def sweep(
    scenario: Scenario,
    runs: Optional[int] = None,
    first_seed: Optional[int] = None,
    threads: Optional[int] = None,
    progress: bool = False,
) -> Sweep: ...
