"""Type stubs of the ris package (see docs/python.md)."""

import os
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
ArrayLike = npt.ArrayLike

__version__: str

class SolverError(RuntimeError):
    """A run that failed to integrate."""

class System:
    """An RIS array; keywords are the fields `ris system` writes, flat."""

    def __init__(
        self,
        *,
        cabinets: int = ...,
        ex: float = ...,
        ey: float = ...,
        slope: float = ...,
        so: float = ...,
        lip: str = ...,
        damping_scale: float = ...,
        cabinet: Sequence[Dict[str, float]] = ...,
        **fields: Any,
    ) -> None: ...
    @staticmethod
    def from_toml(path: PathLike) -> System: ...
    def to_toml(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def cabinets(self) -> int: ...
    @property
    def ex(self) -> float: ...
    @property
    def ey(self) -> float: ...
    @property
    def listed(self) -> bool: ...
    @property
    def cabinet_list(self) -> List[Dict[str, float]]: ...

class Record:
    """A floor-motion record: times in s, accelerations in m/s^2."""

    def __init__(
        self,
        t: ArrayLike,
        ag: Optional[ArrayLike] = None,
        *,
        agx: Optional[ArrayLike] = None,
        agy: Optional[ArrayLike] = None,
        name: str = "array",
    ) -> None: ...
    @staticmethod
    def read(path: PathLike) -> Record: ...
    @staticmethod
    def builtin() -> Record: ...
    @staticmethod
    def free_response() -> Record: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def agx(self) -> np.ndarray: ...
    @property
    def agy(self) -> np.ndarray: ...
    @property
    def name(self) -> str: ...
    @property
    def biaxial(self) -> bool: ...
    @property
    def duration(self) -> float: ...
    @property
    def warnings(self) -> List[str]: ...
    def __len__(self) -> int: ...

class Run:
    """One run: the fields of `ris simulate`'s JSON line, and its history."""

    history: Optional[Dict[str, np.ndarray]]
    model: str
    method: str
    cabinets: int
    ex_m: float
    ey_m: float
    record: str
    angle_deg: float
    scale: float
    duration_s: float
    a_max_g: float
    a_max_time_s: float
    a_max_cabinet: int
    d_max_m: float
    d_max_time_s: float
    d_max_bearing: int
    theta_max_rad: float
    theta_max_time_s: float
    theta_o_rad: float
    impact: bool
    impact_limit_m: float
    first_impact_time_s: Optional[float]
    steps: int
    rejected: int
    rhs_evals: int
    jac_evals: int
    factorisations: int
    kink_events: int
    method_switches: int
    kinks: bool
    kink_redo_error: float
    kink_error: float
    rtol: float
    atol: float
    peak_sampling: str
    wall_s: float
    warnings: List[str]
    def to_dict(self) -> Dict[str, Any]: ...

class Study:
    """A finished study."""

    results: Dict[str, np.ndarray]
    performance: Dict[str, np.ndarray]
    summary: Dict[str, Any]
    out: Optional[str]
    def to_pandas(self) -> Tuple[Any, Any]: ...

def simulate(
    system: System,
    record: Record,
    scale: float = 1.0,
    angle: float = 0.0,
    method: str = "dopri5",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    duration: Optional[float] = None,
    kinks: bool = True,
    kink_redo_error: float = 0.0,
    kink_error: float = 0.1,
    model: Optional[str] = None,
    history_dt: Optional[float] = 0.01,
    peak_dt: float = 1e-3,
    peaks: str = "dense",
    max_steps: Optional[int] = None,
) -> Run: ...
def ida(
    records: Optional[Sequence[Record]] = None,
    cabinets: Optional[Sequence[int]] = None,
    ex: Optional[Sequence[float]] = None,
    ey: Optional[Sequence[float]] = None,
    angles: Sequence[float] = (0.0, 90.0),
    scales: Optional[Iterable[float]] = None,
    system: Optional[System] = None,
    method: str = "dopri5",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    threads: Optional[int] = None,
    out: Optional[PathLike] = None,
    progress: bool = True,
    kinks: bool = True,
    kink_redo_error: float = 0.0,
    kink_error: float = 0.1,
    model: Optional[str] = None,
    max_steps: Optional[int] = None,
    plots: bool = True,
) -> Study: ...
def calibrate(
    records: Sequence[PathLike],
    fit: Sequence[str] = ("slope", "damping_scale"),
    cabinets: Optional[int] = None,
    ey: Optional[float] = None,
    bounds: Optional[Dict[str, Tuple[Optional[float], Optional[float]]]] = None,
    window: Optional[Tuple[float, float]] = None,
    system: Optional[System] = None,
    rtol: float = 1e-8,
    max_iterations: int = 40,
) -> Dict[str, Any]: ...
def spectrum(
    record: Record,
    damping: float = 0.05,
    periods: Optional[ArrayLike] = None,
) -> Tuple[np.ndarray, np.ndarray]: ...
