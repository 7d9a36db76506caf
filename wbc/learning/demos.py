"""Demonstration files: the documented format, validated loading, and writing.

One file holds one demonstration of one stage: the EE pose and the squeeze force
sampled along time.  SI units, world frame (the robot's base frame).

CSV (``.csv``)
    Optional comment lines starting with ``#`` (e.g. ``# stage: carry``), then one
    header line of column names, then one line per sample, comma-separated::

        # wbc demonstration v1
        t,x,y,z,qx,qy,qz,qw,f
        0.00,0.612,-0.203,0.101,0.0,1.0,0.0,0.0,19.8
        0.02,0.613,-0.201,0.101,0.0,1.0,0.0,0.0,19.9

    ========  ========  ======================================================
    column    unit      meaning
    ========  ========  ======================================================
    t         s         time, strictly increasing (any origin)
    x, y, z   m         EE position, world frame (required; or x, y for a
                        planar position, or p0, p1, ... for any dimension,
                        in the user's units)
    qx..qw    1         EE orientation, unit quaternion, scalar last
                        (all four or none; required for a "move" stage that
                        learns orientation)
    f         N         squeeze force on the object, positive when
                        compressing (required for a "carry" stage)
    ========  ========  ======================================================

    Other columns (e.g. a full wrench ``fx, fy, fz``) are allowed and ignored.
    Column order does not matter; names are case-sensitive.

NPZ (``.npz``)
    Arrays ``t`` (n,), ``position`` (n, 3), optionally ``quaternion`` (n, 4) scalar
    last and ``force`` (n,), same units.

Validation (each failure is a :class:`wbc.errors.ConfigError` naming the file, the
row/column and the value): missing columns, a cell that is not a number, NaN or
inf, time not strictly increasing, fewer than ``min_samples`` samples, and unit
slips caught by range checks: a duration beyond ``max_duration`` (10 min: time in
milliseconds), a quaternion whose norm is off by more than ``quaternion_tol``
(quaternions within it are renormalised), and, where a robot's workspace is
involved (an EE position ``x, y, z`` in metres: :data:`ROBOT_WORKSPACE`), a position
beyond 3 m (a position in millimetres) or a force beyond 1000 N.  Positions of other
dimensions, and arrays given from Python, are in the user's units.  Quaternion signs are
made continuous along the path (``q`` and ``-q`` are the same orientation).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wbc.errors import ConfigError
from wbc.learning import orientation as so3

POSITION_COLUMNS = ("x", "y", "z")
QUATERNION_COLUMNS = ("qx", "qy", "qz", "qw")
FORCE_COLUMN = "f"
FORMAT_LINE = "# wbc demonstration v1"


@dataclass(frozen=True)
class DemoLimits:
    """Range checks that catch unit slips.

    Positions and forces are in the user's units unless a robot's workspace is
    involved: ``max_position``/``max_force`` are None by default (no check), and
    :data:`ROBOT_WORKSPACE` (3 m, 1000 N) is what :func:`load_demo` applies to a
    file of the EE format (``x, y, z`` in metres, world frame).  Time is always in
    seconds (``max_duration``)."""

    min_samples: int = 20
    max_position: float | None = None  # e.g. 3 m: an arm's workspace (a position in mm)
    max_duration: float = 600.0  # s; a time column in ms is far beyond
    max_force: float | None = None  # e.g. 1000 N
    quaternion_tol: float = 1e-2  # allowed | |q| - 1 |


#: the robot-workspace check of EE demonstrations in metres and newtons
ROBOT_WORKSPACE = DemoLimits(max_position=3.0, max_force=1000.0)


@dataclass(frozen=True)
class Demonstration:
    """One demonstration: ``t`` [s] (n,), ``position`` (n, d) in the user's units (an EE
    position: metres, world frame), ``quaternion`` (n, 4) scalar-last or None, ``force``
    (n,) or None (the squeeze force [N] of a carry).

    Build it with :meth:`from_arrays` (validates) or :func:`load_demo`.
    """

    t: NDArray[np.float64]
    position: NDArray[np.float64]
    quaternion: NDArray[np.float64] | None = None
    force: NDArray[np.float64] | None = None
    source: str | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    @classmethod
    def from_arrays(cls, t: ArrayLike, position: ArrayLike, quaternion: ArrayLike | None = None,
                    force: ArrayLike | None = None, *, source: str | Path | None = None,
                    limits: DemoLimits | None = None) -> Demonstration:
        """Validate arrays (see the module docstring) and build a demonstration."""
        lim = limits or DemoLimits()
        src = str(source) if source is not None else None
        t_arr = _array(t, "t", src, ndim=1)
        n = t_arr.size
        pos = _array(np.asarray(position)[:, None] if np.ndim(position) == 1 else position,
                     "position", src, ndim=2)
        if pos.shape[0] != n or pos.shape[1] < 1:
            raise ConfigError(f"expected shape ({n}, d) (one row per time)", file=src,
                              field="array 'position'", value=pos.shape)
        quat = None if quaternion is None else _array(quaternion, "quaternion", src, ndim=2,
                                                      shape=(n, 4))
        frc = None
        if force is not None:
            frc = np.asarray(force)
            if frc.ndim == 2 and frc.shape[1] == 1:
                frc = frc[:, 0]
            frc = _array(frc, "force", src, ndim=1, shape=(n,))
        cols = {"t": t_arr[:, None]}
        cols.update({c: pos[:, i:i + 1] for i, c in enumerate(_position_columns(pos.shape[1]))})
        if quat is not None:
            cols.update({c: quat[:, i:i + 1] for i, c in enumerate(QUATERNION_COLUMNS)})
        if frc is not None:
            cols[FORCE_COLUMN] = frc[:, None]
        _check(cols, src, lim)
        if quat is not None:
            quat = so3.make_continuous(quat / np.linalg.norm(quat, axis=1, keepdims=True))
        return cls(t=t_arr.copy(), position=pos.copy(), quaternion=quat,
                   force=None if frc is None else frc.copy(), source=src)

    def signals(self, with_force: bool = True) -> NDArray[np.float64]:
        """``[x, y, z(, f)]`` as one ``(n, 3|4)`` array."""
        if with_force:
            if self.force is None:
                raise ValueError(f"demonstration {self.source or ''} has no force".strip())
            return np.column_stack([self.position, self.force])
        return self.position.copy()


def _array(value: ArrayLike, name: str, src: str | None, *, ndim: int,
           shape: tuple[int, ...] | None = None) -> NDArray[np.float64]:
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "fiu":  # booleans, complex, strings, objects, records
            if raw.dtype.kind != "O":
                raise TypeError(f"expected real numbers, got dtype {raw.dtype}")
            raw = np.asarray(value, dtype=float)
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"not a numeric array: {exc}", file=src, field=f"array '{name}'") \
            from None
    if arr.ndim != ndim or (shape is not None and arr.shape != shape):
        want = shape if shape is not None else f"{ndim}-D"
        raise ConfigError(f"expected shape {want}", file=src, field=f"array '{name}'",
                          value=arr.shape)
    return arr


def _check(cols: dict[str, NDArray[np.float64]], src: str | None, lim: DemoLimits) -> None:
    """Validate columns (each ``(n, 1)``); rows are reported 1-based (data rows)."""
    n = cols["t"].shape[0]
    if n < lim.min_samples:
        raise ConfigError(f"too few samples: need at least {lim.min_samples}", file=src,
                          field="rows", value=n)
    for name, col in cols.items():
        bad = np.flatnonzero(~np.isfinite(col[:, 0]))
        if bad.size:
            r = int(bad[0])
            raise ConfigError("value is not finite (NaN or inf)", file=src,
                              field=f"row {r + 1}, column '{name}'", value=float(col[r, 0]))
    t = cols["t"][:, 0]
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0.0)
    if bad.size:
        r = int(bad[0]) + 1
        raise ConfigError(f"time must be strictly increasing; the previous row has "
                          f"t = {float(t[r - 1])!r}",
                          file=src, field=f"row {r + 1}, column 't'", value=float(t[r]))
    if t[-1] - t[0] > lim.max_duration:
        raise ConfigError(f"duration {t[-1] - t[0]:g} exceeds {lim.max_duration:g} s: "
                          "is the time column in milliseconds? (seconds expected)", file=src,
                          field="column 't'", value=float(t[-1]))
    positions = [c for c in cols if c not in ("t", FORCE_COLUMN, *QUATERNION_COLUMNS)]
    for name in positions if lim.max_position is not None else ():
        col = cols[name][:, 0]
        r = int(np.argmax(np.abs(col)))
        if abs(col[r]) > lim.max_position:
            raise ConfigError(f"|{name}| exceeds {lim.max_position:g} m, the robot-workspace "
                              "check of an EE position: is it in millimetres? (metres "
                              "expected; limits=DemoLimits() checks no units)", file=src,
                              field=f"row {r + 1}, column '{name}'", value=float(col[r]))
    if FORCE_COLUMN in cols and lim.max_force is not None:
        col = cols[FORCE_COLUMN][:, 0]
        r = int(np.argmax(np.abs(col)))
        if abs(col[r]) > lim.max_force:
            raise ConfigError(f"|f| exceeds {lim.max_force:g} N (newtons expected)", file=src,
                              field=f"row {r + 1}, column '{FORCE_COLUMN}'",
                              value=float(col[r]))
    if QUATERNION_COLUMNS[0] in cols:
        q = np.hstack([cols[c] for c in QUATERNION_COLUMNS])
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > lim.quaternion_tol)
        if bad.size:
            r = int(bad[0])
            raise ConfigError(f"quaternion norm {norm[r]:.6g} is not 1 (unit quaternion "
                              "(qx, qy, qz, qw) expected)", file=src,
                              field=f"row {r + 1}, columns 'qx'..'qw'",
                              value=[float(v) for v in q[r]])


# ----------------------------------------------------------------------- loading
def _position_columns(n: int) -> tuple[str, ...]:
    return POSITION_COLUMNS[:n] if n <= 3 else tuple(f"p{i}" for i in range(n))


def load_demo(path: str | Path, *, limits: DemoLimits | None = None) -> Demonstration:
    """Load and validate one demonstration file (``.csv`` or ``.npz``).

    ``limits`` default to :data:`ROBOT_WORKSPACE` for an EE position (three columns
    ``x, y, z``, metres) and to no unit check for any other position."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("file not found", file=path)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        return _load_csv(path, limits)
    if suffix == ".npz":
        return _load_npz(path, limits)
    raise ConfigError("unknown demonstration format (expected .csv or .npz)", file=path,
                      value=path.suffix, has_value=True)


def load_demos(paths: str | Path | Iterable[str | Path], *,
               limits: DemoLimits | None = None) -> list[Demonstration]:
    """Load several files, or every ``*.csv``/``*.npz`` of a folder (sorted by name)."""
    if isinstance(paths, (str, Path)) and Path(paths).is_dir():
        folder = Path(paths)
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".csv", ".npz"))
        if not files:
            raise ConfigError("no .csv or .npz demonstrations in this folder", file=folder)
    elif isinstance(paths, (str, Path)):
        files = [Path(paths)]
    else:
        files = [Path(p) for p in paths]
    return [load_demo(p, limits=limits) for p in files]


def _load_csv(path: Path, limits: DemoLimits | None) -> Demonstration:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read: {exc}", file=path) from None
    lines = text.splitlines()
    header_at = next((i for i, ln in enumerate(lines)
                      if ln.strip() and not ln.lstrip().startswith("#")), None)
    if header_at is None:
        raise ConfigError("no header line (expected column names such as t,x,y,z,...)",
                          file=path)
    try:
        return _parse_csv(path, lines, header_at, limits)
    except csv.Error as exc:  # e.g. a NUL byte in the file
        raise ConfigError(f"not a readable CSV file: {exc}", file=path) from None


def _parse_csv(path: Path, lines: list[str], header_at: int,
               limits: DemoLimits | None) -> Demonstration:
    header = [h.strip() for h in next(csv.reader([lines[header_at]]))]
    seen: set[str] = set()
    for h in header:
        if h in seen:
            raise ConfigError("duplicate column", file=path, field=f"column '{h}'")
        seen.add(h)
    if "p0" in seen:  # a position of any dimension: p0, p1, ... (the user's units)
        pos_cols = [f"p{i}" for i in range(len(header)) if f"p{i}" in seen]
        pos_cols = pos_cols[:next((i for i, c in enumerate(pos_cols) if c != f"p{i}"),
                                  len(pos_cols))]
    elif "x" in seen and "y" in seen and "z" not in seen:
        pos_cols = ["x", "y"]  # a planar position (the user's units)
    else:
        pos_cols = list(POSITION_COLUMNS)  # an EE position [m], world frame
    required = ["t", *pos_cols]
    missing = [c for c in required if c not in seen]
    if missing:
        raise ConfigError(f"missing column(s) {missing}; the header has {header}", file=path,
                          field=f"column '{missing[0]}'")
    quat_present = [c for c in QUATERNION_COLUMNS if c in seen]
    if quat_present and len(quat_present) != 4:
        absent = [c for c in QUATERNION_COLUMNS if c not in seen]
        raise ConfigError(f"quaternion columns come as all four of {list(QUATERNION_COLUMNS)}; "
                          f"missing {absent}", file=path, field=f"column '{absent[0]}'")
    wanted = required + (list(QUATERNION_COLUMNS) if quat_present else []) + \
        ([FORCE_COLUMN] if FORCE_COLUMN in seen else [])
    index = {c: header.index(c) for c in wanted}
    values: dict[str, list[float]] = {c: [] for c in wanted}
    row = 0
    for lineno, line in enumerate(lines[header_at + 1:], start=header_at + 2):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        row += 1
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise ConfigError(f"line {lineno} has {len(cells)} cells, the header has "
                              f"{len(header)}", file=path, field=f"row {row}", value=line,
                              has_value=True)
        for c in wanted:
            cell = cells[index[c]].strip()
            try:
                v = float(cell)
            except ValueError:
                raise ConfigError(f"line {lineno}: not a number", file=path,
                                  field=f"row {row}, column '{c}'", value=cell,
                                  has_value=True) from None
            values[c].append(v)
    arr = {c: np.asarray(v, dtype=float) for c, v in values.items()}
    if row == 0:
        raise ConfigError("no data rows after the header", file=path, field="rows", value=0)
    quat = np.column_stack([arr[c] for c in QUATERNION_COLUMNS]) if quat_present else None
    if limits is None and pos_cols == list(POSITION_COLUMNS):
        limits = ROBOT_WORKSPACE
    return Demonstration.from_arrays(arr["t"], np.column_stack([arr[c] for c in pos_cols]),
                                     quat, arr.get(FORCE_COLUMN), source=path, limits=limits)


def _load_npz(path: Path, limits: DemoLimits | None) -> Demonstration:
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):  # a .npy renamed .npz: one bare array
                raise ValueError("a single array, not an archive of named arrays")
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:  # noqa: BLE001 - truncated/corrupt archives raise zipfile,
        # zlib, EOF and value errors from deep inside numpy: all mean "not readable"
        raise ConfigError(f"not a readable .npz file: {type(exc).__name__}: {exc}",
                          file=path) from None
    for key in ("t", "position"):
        if key not in arrays:
            raise ConfigError(f"missing array; the file has {sorted(arrays)}", file=path,
                              field=f"array '{key}'")
    pos = arrays["position"]
    if limits is None and pos.ndim == 2 and pos.shape[1] == 3:
        limits = ROBOT_WORKSPACE
    return Demonstration.from_arrays(arrays["t"], pos, arrays.get("quaternion"),
                                     arrays.get("force"), source=path, limits=limits)


# ----------------------------------------------------------------------- writing
def save_demo(demo: Demonstration, path: str | Path) -> Path:
    """Write ``demo`` in the format given by the suffix (``.csv`` or ``.npz``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        arrays = {"t": demo.t, "position": demo.position}
        if demo.quaternion is not None:
            arrays["quaternion"] = demo.quaternion
        if demo.force is not None:
            arrays["force"] = demo.force
        np.savez(path, **arrays)
        return path
    if suffix != ".csv":
        raise ConfigError("unknown demonstration format (expected .csv or .npz)", file=path,
                          value=path.suffix, has_value=True)
    cols: list[tuple[str, NDArray[np.float64]]] = [("t", demo.t)]
    cols += [(c, demo.position[:, i])
             for i, c in enumerate(_position_columns(demo.position.shape[1]))]
    if demo.quaternion is not None:
        cols += [(c, demo.quaternion[:, i]) for i, c in enumerate(QUATERNION_COLUMNS)]
    if demo.force is not None:
        cols.append((FORCE_COLUMN, demo.force))
    data = np.column_stack([c for _, c in cols])
    with path.open("w") as fh:
        fh.write(f"{FORMAT_LINE}\n# units: t [s], x y z [m] world, q (x, y, z, w), f [N]\n")
        fh.write(",".join(n for n, _ in cols) + "\n")
        for row in data:
            fh.write(",".join(_fmt(v) for v in row) + "\n")
    return path


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else str(v)


def as_demonstrations(items: Sequence[Demonstration | Sequence[ArrayLike | None]]
                      ) -> list[Demonstration]:
    """Accept demonstrations or tuples ``(t, position, quaternion, force)`` (``quaternion``
    and ``force`` may be None or left off); tuples are validated like files."""
    out = []
    for i, item in enumerate(items):
        if isinstance(item, Demonstration):
            out.append(item)
            continue
        parts = list(item)
        if not 2 <= len(parts) <= 4:
            raise ConfigError("a demonstration tuple is (t, position, quaternion, force)",
                              field=f"demos[{i}]", value=len(parts))
        parts += [None] * (4 - len(parts))
        out.append(Demonstration.from_arrays(parts[0], parts[1], parts[2], parts[3],
                                             source=f"demos[{i}]"))
    return out
