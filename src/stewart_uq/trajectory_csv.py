"""Trajectory CSV files: the columns, reading them into arrays, and writing any trajectory in the same format.

A file has a header row and one row per sample: ``t,x,y,z,roll,pitch,yaw`` (``t`` [s], ``x, y, z`` [m], the
fixed-axis XYZ angles ``a, b, g`` [rad] with ``R = Rz(g) Ry(b) Rx(a)``, docs/conventions.md) or
``t,x,y,z,roll_deg,pitch_deg,yaw_deg`` with the angles in degrees; the columns may come in any order.
:func:`read_csv` returns the columns as arrays (in radians) and says exactly what is wrong with a file that cannot
be read; :class:`stewart_uq.trajectory.CsvTrajectory` interpolates them (``CsvTrajectory.from_csv``).
:func:`to_csv` writes samples of any trajectory in the format read back.
"""

from __future__ import annotations

import csv
import difflib
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._checks import as_times
from .rotations import euler_xyz_from_matrix

__all__ = ["CSV_COLUMNS", "CSV_COLUMNS_DEG", "CsvFormatError", "read_csv", "to_csv"]

FloatArray = NDArray[np.float64]

#: Columns of a trajectory CSV file with angles in radians (or in degrees with ``angles="deg"``).
CSV_COLUMNS: tuple[str, ...] = ("t", "x", "y", "z", "roll", "pitch", "yaw")
#: Columns of a trajectory CSV file with angles in degrees.
CSV_COLUMNS_DEG: tuple[str, ...] = ("t", "x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg")


class CsvFormatError(ValueError):
    """A trajectory CSV file that cannot be read (a :class:`ValueError`)."""


def read_csv(
    path: str | os.PathLike[str],
    *,
    angles: Literal["deg", "rad"] | None = None,
    columns: Mapping[str, str] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The time, position and angle columns of a trajectory CSV file.

    Parameters
    ----------
    path : str or path-like
        CSV file with a header row (see the module docstring); columns are named exactly, and unknown or
        missing names are errors.
    angles : {"deg", "rad"}, optional
        Unit of ``roll, pitch, yaw``.  Default: radians for the plain names, degrees for the ``_deg`` names
        (``"rad"`` with ``_deg`` names is an error).
    columns : mapping, optional
        The file's names of our columns, ``{"t": "time", "x": "px", ...}`` (those not given keep their
        names), for files exported by other tools.

    Returns
    -------
    t : ndarray, shape (n,)
        Times [s], as written (at least 6 rows).
    p : ndarray, shape (n, 3)
        Positions [m].
    angles : ndarray, shape (n, 3)
        Fixed-axis XYZ angles [rad].

    Raises
    ------
    CsvFormatError
        Missing, misspelt, duplicated or unknown columns (with the closest valid name), fewer than 6 rows,
        non-numeric / NaN / infinite values (with the line number).
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8-sig") as fh:
        rows = [(i + 1, row) for i, row in enumerate(csv.reader(fh))]
    rows = [(line, row) for line, row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise CsvFormatError(f"{path}: empty file; expected a header row {','.join(CSV_COLUMNS)}")
    _, header_raw = rows[0]
    header = [h.strip() for h in header_raw]
    if columns:
        allowed = set(CSV_COLUMNS) | set(CSV_COLUMNS_DEG)
        for ours, theirs in columns.items():
            if ours not in allowed:
                close = difflib.get_close_matches(str(ours), sorted(allowed), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise CsvFormatError(f"columns: {ours!r} is not a column name{hint} (names: "
                                     f"{', '.join(CSV_COLUMNS)}, or {', '.join(CSV_COLUMNS_DEG[4:])})")
            if theirs not in header:
                raise CsvFormatError(f"{path}: columns maps {ours!r} to {theirs!r}, which is not in the "
                                     f"header ({', '.join(header)})")
        rename = {theirs: ours for ours, theirs in columns.items()}
        header = [rename.get(h, h) for h in header]
    names, in_degrees = _resolve_columns(header, angles, path)
    data = np.empty((len(rows) - 1, 7))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise CsvFormatError(f"{path}, line {line}: expected {len(header)} values, got {len(row)}")
        for j, col in enumerate(names):
            cell = row[header.index(col)].strip()
            try:
                value = float(cell)
            except ValueError:
                raise CsvFormatError(f"{path}, line {line}, column {col!r}: {cell!r} is not a number") \
                    from None
            if not math.isfinite(value):
                raise CsvFormatError(f"{path}, line {line}, column {col!r}: value {cell!r} is not finite")
            data[r, j] = value
    if data.shape[0] < 6:
        raise CsvFormatError(
            f"{path}: a quintic spline needs at least 6 data rows, got {data.shape[0]}"
        )
    ang = data[:, 4:7]
    if in_degrees:
        ang = np.radians(ang)
    return data[:, 0], data[:, 1:4], ang


def _resolve_columns(
    header: Sequence[str], angles: str | None, path: Path
) -> tuple[tuple[str, ...], bool]:
    """Pick the column set of a CSV header; return it and whether angles are in degrees."""
    if angles not in (None, "deg", "rad"):
        raise ValueError(f"angles = {angles!r} must be 'deg', 'rad' or None")
    dupes = sorted({h for h in header if header.count(h) > 1})
    if dupes:
        raise CsvFormatError(f"{path}: duplicated column(s) {', '.join(map(repr, dupes))}")
    has_deg = any(h in CSV_COLUMNS_DEG[4:] for h in header)
    has_rad = any(h in CSV_COLUMNS[4:] for h in header)
    if has_deg and has_rad:
        raise CsvFormatError(
            f"{path}: mixed angle columns; use either roll,pitch,yaw or roll_deg,pitch_deg,yaw_deg"
        )
    columns = CSV_COLUMNS_DEG if has_deg else CSV_COLUMNS
    if has_deg and angles == "rad":
        raise CsvFormatError(f"{path}: angles='rad' contradicts the column names {', '.join(CSV_COLUMNS_DEG[4:])}")
    missing = [c for c in columns if c not in header]
    unknown = [h for h in header if h not in columns]
    if missing or unknown:
        parts = []
        for m in missing:
            close = difflib.get_close_matches(m, [u for u in unknown], n=1, cutoff=0.5)
            close += [u for u in unknown if u.lower() == m.lower() and u not in close]
            hint = f" (found {close[0]!r}: misspelt?)" if close else ""
            parts.append(f"missing column {m!r}{hint}")
        for u in unknown:
            close = difflib.get_close_matches(u.lower(), list(columns), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            parts.append(f"unknown column {u!r}{hint}")
        raise CsvFormatError(
            f"{path}: {'; '.join(parts)}. Expected the header {','.join(CSV_COLUMNS)} "
            f"(or {','.join(CSV_COLUMNS_DEG)})"
        )
    return columns, has_deg or angles == "deg"


def _is_trajectory(x: Any) -> bool:
    return callable(getattr(x, "evaluate", None)) and callable(getattr(x, "time_grid", None))


def to_csv(
    path: str | os.PathLike[str],
    trajectory: Any,
    times: ArrayLike | None = None,
    *,
    angles: Literal["deg", "rad"] = "rad",
) -> Path:
    """Write samples of any trajectory in the format read by :meth:`CsvTrajectory.from_csv`.

    Parameters
    ----------
    path : str or path-like
        Output file (overwritten).
    trajectory : Trajectory
        Trajectory to sample (:class:`stewart_uq.trajectory.Trajectory`).
    times : array_like, shape (n_t,), optional
        Sample times [s]; default ``trajectory.time_grid(1e-3)`` (1 ms over
        ``[0, t_end]``).  To be readable back they must start at 0.
    angles : {"rad", "deg"}
        Write ``roll,pitch,yaw`` [rad] (default) or ``roll_deg,...`` [deg].

    Returns
    -------
    pathlib.Path
        The written file.

    Notes
    -----
    Angles are extracted from ``R`` with :func:`~stewart_uq.rotations.euler_xyz_from_matrix` and
    unwrapped over time; values are written with 17 significant digits.
    """
    if _is_trajectory(path) or not _is_trajectory(trajectory):
        raise TypeError(f"to_csv(path, trajectory): expected a file path and a Trajectory, got "
                        f"{type(path).__name__} and {type(trajectory).__name__}")
    if angles not in ("deg", "rad"):
        raise ValueError(f"angles = {angles!r} must be 'deg' or 'rad'")
    t = trajectory.time_grid(1e-3) if times is None else as_times(times)
    sample = trajectory.evaluate(t)
    ang = np.unwrap(euler_xyz_from_matrix(sample.R), axis=0)
    columns = CSV_COLUMNS
    if angles == "deg":
        ang = np.degrees(ang)
        columns = CSV_COLUMNS_DEG
    data = np.column_stack([t, sample.p, ang])
    path = Path(path)
    np.savetxt(path, data, fmt="%.17g", delimiter=",", header=",".join(columns), comments="")
    return path
