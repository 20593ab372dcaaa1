"""ris for Python: rolling isolation system arrays, simulated, studied and fitted.

The physics, the studies and the fits are ris's Rust libraries (``ris._native``); this
package converts to and from numpy and adds the progress bar and pandas tables. Units
are SI (m, s, rad, kg); accelerations in records are m/s^2 and in results g.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import tempfile
import time
import warnings
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import Record, SolverError, System

__all__ = [
    "Record",
    "Run",
    "SolverError",
    "Study",
    "System",
    "calibrate",
    "ida",
    "simulate",
    "spectrum",
]
__version__ = _native.__version__

PathLike = Union[str, "os.PathLike[str]"]


class Run:
    """One run: the fields of ``ris simulate``'s JSON line as attributes, and its history."""

    def __init__(self, report: Dict[str, Any], history: Optional[Dict[str, np.ndarray]]):
        self._report = report
        #: the columns of ``--history`` (t_s, ux_m, ...) as numpy arrays, or None
        self.history = history

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["_report"][name]
        except KeyError:
            raise AttributeError(name) from None

    def to_dict(self) -> Dict[str, Any]:
        """Every field of ``ris simulate``'s JSON line, same names and values."""
        return dict(self._report)

    def __repr__(self) -> str:
        r = self._report
        return (
            f"ris.Run(cabinets={r['cabinets']}, record={r['record']!r}, scale={r['scale']}, "
            f"a_max_g={r['a_max_g']:.4g}, d_max_m={r['d_max_m']:.4g}, impact={r['impact']})"
        )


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
) -> Run:
    """Integrate ``system`` through ``record`` scaled by ``scale`` at ``angle`` degrees.

    The same run as ``ris simulate`` with the same arguments; raises ``ValueError`` for
    bad arguments and ``ris.SolverError`` when the run fails to integrate.
    """
    text, history = _native.simulate(
        system, record, float(scale), float(angle), method, float(rtol), float(atol),
        duration, bool(kinks), float(kink_redo_error), float(kink_error), model, history_dt,
        float(peak_dt),
        peaks, max_steps,
    )
    report = json.loads(text)
    for w in report["warnings"]:
        warnings.warn(w, stacklevel=2)
    return Run(report, history)


def _column(values: List[str]) -> np.ndarray:
    """A CSV column as floats, booleans, or strings (object array) when neither."""
    if values and all(v in ("true", "false") for v in values):
        return np.array([v == "true" for v in values])
    try:
        return np.array([float(v) if v != "" else np.nan for v in values])
    except ValueError:
        return np.array(values, dtype=object)


def _read_csv(path: str) -> Dict[str, np.ndarray]:
    """A CSV file (header line first) as a dict of numpy arrays, one per column."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    return {name: _column([r[i] for r in body]) for i, name in enumerate(header)}


class Study:
    """A finished study: its results and performance tables, and what the run did."""

    def __init__(self, results: Dict[str, np.ndarray], performance: Dict[str, np.ndarray],
                 summary: Dict[str, Any], out: Optional[str]):
        #: the columns of results.csv as numpy arrays
        self.results = results
        #: the columns of performance.csv as numpy arrays
        self.performance = performance
        #: what ``ris ida`` prints: points_run, wall_s, ms_per_point, threads, failed, ...
        self.summary = summary
        #: the directory holding the files, or None when the study ran in a temporary one
        self.out = out

    def to_pandas(self) -> Tuple[Any, Any]:
        """(results, performance) as pandas DataFrames (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.results), pd.DataFrame(self.performance)

    def __repr__(self) -> str:
        s = self.summary
        return (f"ris.Study(points={len(next(iter(self.results.values()), []))}, "
                f"points_run={s['points_run']}, failed={s['failed']}, wall_s={s['wall_s']:.3g})")


class _Progress:
    """A progress bar (tqdm when installed, else a line of text on stderr), shown once a
    study has run for a second."""

    def __init__(self) -> None:
        self.start = time.monotonic()
        self.bar: Any = None
        self.plain = False
        self.last = 0

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None and not self.plain:
            if time.monotonic() - self.start < 1.0:
                return
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, unit="run", desc="ris.ida")
            except ImportError:
                self.plain = True
        if self.bar is not None:
            self.bar.update(done - self.last)
        elif done != self.last or done == total:
            print(f"\rris.ida: {done}/{total} runs", end="", file=sys.stderr, flush=True)
        self.last = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.plain:
            print(file=sys.stderr)


def _opt_list(values, kind):
    """``values`` as a list of ``kind``, or None."""
    return None if values is None else [kind(v) for v in values]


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
) -> Study:
    """The paper's incremental dynamic analysis, as ``ris ida`` runs it.

    ``records`` default to the built-in floor motion and ``scales`` to 0.05 to 1.0 by
    0.05; ``cabinets``, ``ex`` and ``ey`` to the paper's 1, 2, 4, 8; 0; 0, 0.12, 0.24,
    0.36, and for a ``system`` with its cabinets listed one by one to that array (lists
    for it are refused). With ``out`` the study writes (and resumes from) the same files as ``ris ida
    --out``; without, it runs in a temporary directory. Ctrl-C stops it within a second,
    its finished runs kept in ``out``.
    """
    recs = [Record.builtin()] if records is None else list(records)
    grid_scales = _default_scales() if scales is None else [float(s) for s in scales]
    bar = _Progress() if progress else None

    def run(directory: str) -> Study:
        try:
            text = _native.ida(
                recs, _opt_list(cabinets, int), _opt_list(ex, float),
                _opt_list(ey, float), [float(v) for v in angles], grid_scales, system,
                method, float(rtol), float(atol), bool(kinks), float(kink_redo_error),
                float(kink_error), model,
                max_steps, threads,
                directory, bool(plots and out is not None), bar,
            )
        finally:
            if bar is not None:
                bar.close()
        summary = json.loads(text)
        for w in summary["warnings"]:
            warnings.warn(w, stacklevel=3)
        perf = os.path.join(directory, "performance.csv")
        return Study(
            _read_csv(os.path.join(directory, "results.csv")),
            _read_csv(perf) if os.path.exists(perf) else {},
            summary,
            None if out is None else os.fspath(out),
        )

    if out is not None:
        return run(os.fspath(out))
    with tempfile.TemporaryDirectory(prefix="ris-ida-") as d:
        return run(d)


def _default_scales() -> List[float]:
    """0.05 to 1.0 by 0.05, as ``ris ida --scales 0.05:1.0:0.05`` makes them."""
    # the command line's arithmetic: start + k step, rounded to the step's decimals + 3
    return [round((0.05 + k * 0.05) * 1e5) / 1e5 for k in range(20)]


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
) -> Dict[str, Any]:
    """Fit bowl and damping parameters to free-response records (``ris calibrate``).

    Returns the command's JSON as a dict: fitted, stderr, ci95, correlation, rms,
    iterations, status, ...
    """
    b = {k: (None if lo is None else float(lo), None if hi is None else float(hi))
         for k, (lo, hi) in (bounds or {}).items()}
    w = None if window is None else (float(window[0]), float(window[1]))
    text = _native.calibrate(
        [os.fspath(r) for r in records], list(fit), cabinets, ey, b, w, system,
        float(rtol), int(max_iterations),
    )
    return json.loads(text)


def spectrum(
    record: Record,
    damping: float = 0.05,
    periods: Optional[Iterable[float]] = None,
) -> Tuple[np.ndarray, np.ndarray]:
    """Periods (s) and pseudo-spectral accelerations (g) of the record's x component."""
    p = np.geomspace(0.02, 10.0, 200) if periods is None else np.asarray(periods, dtype=float)
    return _native.spectrum(record, float(damping), p)
