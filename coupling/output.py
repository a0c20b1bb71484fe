"""Run outputs: the output folder, atomic files, checkpoints, particle snapshots, CSV series.

Everything here takes plain numpy arrays and Python values and writes files; nothing imports
Numba or dolfinx. The layout of one run's output folder is::

    output/
        summary.json            machine-readable record (:func:`write_json`)
        run.log                 the log of every command (:func:`setup_run_log`)
        checkpoint.h5           restart state (:func:`write_checkpoint`)
        particles.xdmf          ParaView index over the snapshots (:class:`SnapshotWriter`)
        particles/particles_00000.h5 ...
        particles/index.json    the snapshot index, so a resumed run can rebuild the XDMF
        forces_<body>.csv ...   time series (:class:`CsvSeries`)

Files that a crash must not leave half-written (JSON, XDMF, checkpoints, CSV rewrites) are
written to ``<name>.tmp`` in the same folder and moved over the old file with
:func:`os.replace`, which is atomic on POSIX file systems: a reader sees either the old file or
the new one, never a mixture.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import json
import logging
import math
import os
import platform
import re
import shutil
import socket
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

__all__ = [
    "CHECKPOINT_REQUIRED_DATASETS",
    "CsvSeries",
    "OutputExistsError",
    "SnapshotWriter",
    "atomic_write_text",
    "code_dirty",
    "prepare_output_dir",
    "provenance",
    "read_checkpoint",
    "setup_run_log",
    "to_jsonable",
    "write_checkpoint",
    "write_json",
]

CHECKPOINT_REQUIRED_DATASETS = ("position", "velocity", "density", "pressure", "mass", "kind")
"""Root datasets every ``checkpoint.h5`` must hold (others are allowed)."""

CHECKPOINT_REQUIRED_ATTRS = ("time", "step")
"""Root attributes every ``checkpoint.h5`` must hold."""

_INTEGRATOR_GROUP = "integrator"


class OutputExistsError(Exception):
    """The output folder already holds results and the user asked neither to overwrite nor to
    resume. The message is one paragraph meant for the user."""


# --------------------------------------------------------------------------------------------
# Output folder
# --------------------------------------------------------------------------------------------


def prepare_output_dir(path: Path, *, force: bool, resume: bool) -> Path:
    """Create the output folder, or check that an existing one may be used.

    Parameters
    ----------
    path
        The output folder (for example ``cases/<name>/output``).
    force
        Delete everything already in the folder (files and sub-folders) before the run.
    resume
        Keep everything already in the folder; the caller continues from its checkpoint.

    Returns
    -------
    Path
        ``path``, created if it did not exist.

    Raises
    ------
    OutputExistsError
        If the folder exists and is not empty while neither ``force`` nor ``resume`` is set
        (nothing is deleted), or if ``force`` would delete a folder that looks like a source
        tree, a home or root folder, or the current working folder or one of its parents.
    ValueError
        If both ``force`` and ``resume`` are set.
    """
    path = Path(path)
    if force and resume:
        raise ValueError(
            "--force (delete the previous results) and --resume (continue from them) "
            "contradict each other; pass only one."
        )
    if path.exists() and not path.is_dir():
        raise OutputExistsError(
            f"The output path {path} exists and is a file, not a folder. Choose another output "
            "folder or remove that file."
        )
    if path.is_dir() and any(path.iterdir()):
        if resume:
            return path
        if not force:
            raise OutputExistsError(
                f"The output folder {path} already contains results from an earlier run, and "
                "nothing has been changed in it. Pass --force to delete its contents and start "
                "again, or --resume to continue the earlier run from its checkpoint (or choose "
                "another output folder)."
            )
        _refuse_dangerous_clean(path)
        for child in path.iterdir():
            if child.is_dir() and not child.is_symlink():
                shutil.rmtree(child)
            else:
                child.unlink()
    path.mkdir(parents=True, exist_ok=True)
    return path


def _refuse_dangerous_clean(path: Path) -> None:
    """Guard ``--force`` against a mistyped output folder (``--output .``, ``--output ~``)."""
    resolved = path.resolve()
    reasons = []
    if resolved == Path(resolved.anchor):
        reasons.append("it is a file-system root")
    if resolved == Path.home().resolve():
        reasons.append("it is the home folder")
    cwd = Path.cwd().resolve()
    if cwd == resolved or resolved in cwd.parents:
        reasons.append("it is the current working folder or one of its parents")
    if (resolved / ".git").exists():
        reasons.append("it contains a .git repository")
    if reasons:
        raise OutputExistsError(
            f"Refusing to delete the contents of {path} for --force because "
            f"{' and '.join(reasons)}; this looks like a mistyped output folder. Choose a "
            "dedicated output folder such as cases/<name>/output."
        )


# --------------------------------------------------------------------------------------------
# Atomic text and JSON
# --------------------------------------------------------------------------------------------


def _temporary_path(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".tmp")


def _fsync_path(path: Path) -> None:
    """Flush a file (or a folder's entries) to disk; folders cannot be fsynced everywhere."""
    try:
        descriptor = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def _replace_atomically(temporary: Path, path: Path, *, fsync: bool) -> None:
    if fsync:
        _fsync_path(temporary)
    os.replace(temporary, path)
    if fsync:
        _fsync_path(path.parent)


def _write_atomically(path: Path, writer: Callable[[Path], None], *, fsync: bool = True) -> None:
    """Let ``writer`` fill ``<path>.tmp``, then move it over ``path``; on error remove it."""
    path = Path(path)
    temporary = _temporary_path(path)
    try:
        writer(temporary)
        _replace_atomically(temporary, path, fsync=fsync)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` so that readers never see a partial file.

    The text goes to ``path.with_suffix(path.suffix + '.tmp')``, is flushed to disk and then
    moved over ``path`` with :func:`os.replace`.
    """

    def writer(temporary: Path) -> None:
        with open(temporary, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)

    _write_atomically(Path(path), writer)


def to_jsonable(value: Any, *, _where: str = "") -> Any:
    """Convert ``value`` into plain JSON types.

    numpy scalars and arrays become Python numbers and (nested) lists, tuples become lists,
    :class:`~pathlib.Path` becomes ``str``, dataclasses become dicts, and non-finite floats
    (NaN, ±inf) become ``None`` (JSON ``null``), since JSON has no spelling for them.

    Raises
    ------
    TypeError
        For any other type; the message names where in ``value`` it sits.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, np.generic):
        return to_jsonable(value.item(), _where=_where)
    if isinstance(value, np.ndarray):
        return [to_jsonable(item, _where=f"{_where}[{i}]") for i, item in enumerate(value)]
    if isinstance(value, Path):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {
            str(to_jsonable(key)): to_jsonable(item, _where=f"{_where}.{key}")
            for key, item in value.items()
        }
    if isinstance(value, list | tuple):
        return [to_jsonable(item, _where=f"{_where}[{i}]") for i, item in enumerate(value)]
    raise TypeError(
        f"Cannot write {type(value).__name__} at {_where or 'the top level'} as JSON; convert "
        "it to a number, string, list or dict first."
    )


def write_json(path: Path, data: dict) -> None:
    """Write ``data`` as indented JSON, atomically (see :func:`atomic_write_text`).

    Values go through :func:`to_jsonable`: numpy types become Python types and NaN becomes
    ``null``, so the file is always strict JSON.
    """
    text = json.dumps(to_jsonable(data), indent=2, allow_nan=False, ensure_ascii=False)
    atomic_write_text(Path(path), text + "\n")


# --------------------------------------------------------------------------------------------
# Checkpoints
# --------------------------------------------------------------------------------------------


def _check_dataset_name(name: str, what: str) -> None:
    if not isinstance(name, str) or not name or "/" in name or name == ".":
        raise ValueError(f"{what} name {name!r} cannot be an HDF5 dataset name (no '/', not empty)")


def write_checkpoint(
    path: Path,
    state: dict[str, np.ndarray],
    attrs: dict[str, float | int | str],
    extra: dict[str, np.ndarray] | None = None,
) -> None:
    """Write a restart checkpoint to HDF5, atomically.

    Layout: one root dataset per ``state`` key, one root attribute per ``attrs`` key and one
    dataset per ``extra`` key in the group ``integrator/`` (for example the previous rates a
    multi-step integrator needs). Arrays keep their dtype and values bit for bit.

    The file is written to ``<path>.tmp`` in the same folder, flushed to disk and moved over
    ``path`` with :func:`os.replace`, so a crash while writing leaves the previous checkpoint
    intact.

    Parameters
    ----------
    path
        Usually ``output/checkpoint.h5``.
    state
        Particle arrays; must contain :data:`CHECKPOINT_REQUIRED_DATASETS`.
    attrs
        Scalars (float, int, bool, str); must contain ``time`` [s] and ``step``.
    extra
        Integrator arrays, stored under ``integrator/``.

    Raises
    ------
    ValueError
        If a required dataset or attribute is missing or a name is not a valid HDF5 name.
    TypeError
        If an array has a dtype HDF5 cannot store (for example ``object``); the previous
        checkpoint is then left untouched.
    """
    missing = [name for name in CHECKPOINT_REQUIRED_DATASETS if name not in state]
    missing += [f"attribute {name}" for name in CHECKPOINT_REQUIRED_ATTRS if name not in attrs]
    if missing:
        raise ValueError(f"checkpoint {path} is missing {', '.join(missing)}")
    extra = {} if extra is None else extra
    for name in list(state) + list(extra):
        _check_dataset_name(name, "checkpoint dataset")

    def writer(temporary: Path) -> None:
        with h5py.File(temporary, "w") as file:
            for name, array in state.items():
                file.create_dataset(name, data=np.asarray(array))
            for name, value in attrs.items():
                file.attrs[name] = value
            group = file.create_group(_INTEGRATOR_GROUP)
            for name, array in extra.items():
                group.create_dataset(name, data=np.asarray(array))

    _write_atomically(Path(path), writer)


def _python_attr(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def read_checkpoint(
    path: Path,
) -> tuple[dict[str, np.ndarray], dict[str, Any], dict[str, np.ndarray]]:
    """Read a checkpoint written by :func:`write_checkpoint`.

    Returns
    -------
    state : dict[str, numpy.ndarray]
        Root datasets, with the dtype and values they were written with.
    attrs : dict[str, float | int | bool | str]
        Root attributes as Python types.
    extra : dict[str, numpy.ndarray]
        Datasets of the ``integrator/`` group (empty if there were none).
    """
    state: dict[str, np.ndarray] = {}
    extra: dict[str, np.ndarray] = {}
    with h5py.File(Path(path), "r") as file:
        for name, item in file.items():
            if isinstance(item, h5py.Dataset):
                state[name] = item[...]
        attrs = {name: _python_attr(value) for name, value in file.attrs.items()}
        group = file.get(_INTEGRATOR_GROUP)
        if isinstance(group, h5py.Group):
            for name, item in group.items():
                extra[name] = item[...]
    return state, attrs, extra


# --------------------------------------------------------------------------------------------
# Particle snapshots (HDF5 + XDMF)
# --------------------------------------------------------------------------------------------

_SNAPSHOT_PATTERN = re.compile(r"^particles_(\d{5,})\.h5$")
_SNAPSHOT_FOLDER = "particles"
_INDEX_NAME = "index.json"
_XDMF_NAME = "particles.xdmf"

# Small integer types are widened on write: XDMF readers disagree on 1- and 2-byte integers
# (XDMF calls them Char/Short, meshio only knows Int/UInt), while Int 4 is read everywhere.
_WIDEN_TO_INT32 = (np.bool_, np.int8, np.int16, np.uint8, np.uint16)
_XDMF_TYPES = {
    np.dtype(np.float32): ("Float", 4),
    np.dtype(np.float64): ("Float", 8),
    np.dtype(np.int32): ("Int", 4),
    np.dtype(np.int64): ("Int", 8),
    np.dtype(np.uint32): ("UInt", 4),
    np.dtype(np.uint64): ("UInt", 8),
}


@dataclasses.dataclass(frozen=True)
class _SnapshotEntry:
    """One snapshot as the index and the XDMF need it."""

    index: int
    time: float
    step: int
    file: str  # relative to the output folder, with '/' separators
    n: int
    # name -> (attribute type "Scalar"/"Vector", XDMF number type, precision); "position" is
    # the geometry and is listed too (as a Vector).
    fields: dict[str, tuple[str, str, int]]

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "time": self.time,
            "step": self.step,
            "file": self.file,
            "n": self.n,
            "fields": {name: list(spec) for name, spec in self.fields.items()},
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> _SnapshotEntry:
        return cls(
            index=int(data["index"]),
            time=float(data["time"]),
            step=int(data["step"]),
            file=str(data["file"]),
            n=int(data["n"]),
            fields={
                str(name): (str(spec[0]), str(spec[1]), int(spec[2]))
                for name, spec in data["fields"].items()
            },
        )


class SnapshotWriter:
    """Write particle snapshots as one HDF5 file each, indexed by an XDMF 3 time series.

    Each call of :meth:`write` creates ``out_dir/particles/particles_{index:05d}.h5`` with one
    dataset per field and rewrites ``out_dir/particles.xdmf`` (atomically). The XDMF is a
    temporal collection of ``Polyvertex`` grids, one per snapshot, so the particle count may
    change between snapshots. HDF5 references are relative to the XDMF file, so the output
    folder can be moved or copied. VTK's ``vtkXdmfReader`` (ParaView's "Xdmf Reader") reads the
    series (tested when VTK is installed); meshio cannot, as it needs explicit connectivity.

    Positions and vectors are padded with zero columns to three components, as XDMF's ``XYZ``
    geometry and ``Vector`` attributes require. Booleans and 1- or 2-byte integers are widened
    to 32-bit integers, which every XDMF reader understands.

    Parameters
    ----------
    out_dir
        The run's output folder.
    dim
        Spatial dimension of the particle arrays (1, 2 or 3).
    resume_time
        Continue an earlier series: snapshots with time ``<= resume_time`` [s] are kept, later
        ones are deleted, and numbering continues after the last kept one. With ``None`` (a new
        run) any snapshots already in ``out_dir/particles`` are deleted.
    """

    def __init__(self, out_dir: Path, dim: int, *, resume_time: float | None = None) -> None:
        if dim not in (1, 2, 3):
            raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
        self.out_dir = Path(out_dir)
        self.dim = int(dim)
        self.folder = self.out_dir / _SNAPSHOT_FOLDER
        self.xdmf_path = self.out_dir / _XDMF_NAME
        self.index_path = self.folder / _INDEX_NAME
        self.folder.mkdir(parents=True, exist_ok=True)
        self._entries: list[_SnapshotEntry] = []
        self._grids: list[str] = []
        if resume_time is not None:
            self._entries = [e for e in self._load_index() if e.time <= resume_time]
        self._delete_unindexed_files()
        self._grids = [self._grid_xml(entry) for entry in self._entries]
        if self._entries or self.xdmf_path.exists() or self.index_path.exists():
            self._write_index()

    @property
    def entries(self) -> list[dict[str, Any]]:
        """The current index: one dict per snapshot (index, time, step, file, n, fields)."""
        return [entry.to_json() for entry in self._entries]

    @property
    def next_index(self) -> int:
        """The number the next snapshot file will carry."""
        return self._entries[-1].index + 1 if self._entries else 0

    def write(self, time: float, step: int, fields: dict[str, np.ndarray]) -> Path:
        """Write one snapshot and update the XDMF index.

        Parameters
        ----------
        time
            Simulated time [s].
        step
            Time-step number.
        fields
            Must contain ``position`` with shape ``(N, dim)``; every other entry is a
            per-particle scalar ``(N,)`` or vector ``(N, dim)`` (or ``(N, 3)``).

        Returns
        -------
        Path
            The HDF5 file written.
        """
        if "position" not in fields:
            raise ValueError("snapshot fields must include 'position'")
        position = np.asarray(fields["position"])
        if position.ndim != 2 or position.shape[1] != self.dim:
            raise ValueError(
                f"snapshot 'position' must have shape (N, {self.dim}), got {position.shape}"
            )
        n = position.shape[0]
        prepared: dict[str, np.ndarray] = {}
        specs: dict[str, tuple[str, str, int]] = {}
        for name, array in fields.items():
            _check_dataset_name(name, "snapshot field")
            if ":" in name:
                raise ValueError(f"snapshot field name {name!r} may not contain ':'")
            data, spec = self._prepare_field(name, np.asarray(array), n)
            prepared[name] = data
            specs[name] = spec

        index = self.next_index
        relative = f"{_SNAPSHOT_FOLDER}/particles_{index:05d}.h5"
        path = self.out_dir / relative

        def writer(temporary: Path) -> None:
            with h5py.File(temporary, "w") as file:
                file.attrs["time"] = float(time)
                file.attrs["step"] = int(step)
                file.attrs["index"] = index
                file.attrs["dim"] = self.dim
                for name, data in prepared.items():
                    file.create_dataset(name, data=data)

        # Snapshots are not fsynced: losing the last one in a power cut is acceptable, and
        # forcing megabytes to disk at every output would slow the run.
        _write_atomically(path, writer, fsync=False)
        entry = _SnapshotEntry(index, float(time), int(step), relative, n, specs)
        self._entries.append(entry)
        self._grids.append(self._grid_xml(entry))
        self._write_index()
        return path

    # ----------------------------------------------------------------------------------------

    def _prepare_field(
        self, name: str, array: np.ndarray, n: int
    ) -> tuple[np.ndarray, tuple[str, str, int]]:
        if array.shape[:1] != (n,) or array.ndim not in (1, 2):
            raise ValueError(
                f"snapshot field {name!r} must have shape ({n},) or ({n}, {self.dim}), "
                f"got {array.shape}"
            )
        if array.ndim == 2:
            columns = array.shape[1]
            if columns not in (self.dim, 3):
                raise ValueError(
                    f"snapshot field {name!r} must have {self.dim} or 3 columns, got {columns}"
                )
            if columns < 3:
                padded = np.zeros((n, 3), dtype=array.dtype)
                padded[:, :columns] = array
                array = padded
        if array.dtype.type in _WIDEN_TO_INT32:
            array = array.astype(np.int32)
        if array.dtype.byteorder not in ("=", "|"):
            array = array.astype(array.dtype.newbyteorder("="))
        if array.dtype not in _XDMF_TYPES:
            raise TypeError(
                f"snapshot field {name!r} has dtype {array.dtype}; use a float or integer type"
            )
        number_type, precision = _XDMF_TYPES[array.dtype]
        kind = "Scalar" if array.ndim == 1 else "Vector"
        return np.ascontiguousarray(array), (kind, number_type, precision)

    def _grid_xml(self, entry: _SnapshotEntry) -> str:
        def data_item(name: str, columns: int, number_type: str, precision: int) -> str:
            dims = f"{entry.n} {columns}" if columns > 1 else f"{entry.n}"
            return (
                f'<DataItem Dimensions="{dims}" DataType="{number_type}" '
                f'Precision="{precision}" Format="HDF">{entry.file}:/{name}</DataItem>'
            )

        indent = "      "
        lines = [
            f'{indent}<Grid Name={quoteattr(f"particles_{entry.index:05d}")} GridType="Uniform">',
            f'{indent}  <Time Value="{entry.time!r}" />',
            # Polyvertex without connectivity (particle i is vertex i), the form particle codes
            # such as SWIFT write for ParaView; it keeps the snapshots free of an index array.
            f'{indent}  <Topology TopologyType="Polyvertex" NumberOfElements="{entry.n}" '
            f'NodesPerElement="1" />',
        ]
        _, number_type, precision = entry.fields["position"]
        lines += [
            f'{indent}  <Geometry GeometryType="XYZ">',
            f"{indent}    {data_item('position', 3, number_type, precision)}",
            f"{indent}  </Geometry>",
        ]
        for name, (kind, number_type, precision) in entry.fields.items():
            if name == "position":
                continue
            columns = 3 if kind == "Vector" else 1
            lines += [
                f'{indent}  <Attribute Name={quoteattr(name)} AttributeType="{kind}" '
                f'Center="Node">',
                f"{indent}    {data_item(name, columns, number_type, precision)}",
                f"{indent}  </Attribute>",
            ]
        lines.append(f"{indent}</Grid>")
        return "\n".join(lines)

    def _write_index(self) -> None:
        write_json(self.index_path, {"snapshots": [e.to_json() for e in self._entries]})
        text = "\n".join(
            [
                '<?xml version="1.0" encoding="utf-8"?>',
                '<Xdmf Version="3.0" xmlns:xi="http://www.w3.org/2001/XInclude">',
                "  <Domain>",
                '    <Grid Name="particles" GridType="Collection" CollectionType="Temporal">',
                *self._grids,
                "    </Grid>",
                "  </Domain>",
                "</Xdmf>",
                "",
            ]
        )
        atomic_write_text(self.xdmf_path, text)

    def _load_index(self) -> list[_SnapshotEntry]:
        """Read ``particles/index.json``; if it is missing or damaged, rebuild it from files."""
        entries: list[_SnapshotEntry] | None = None
        try:
            data = json.loads(self.index_path.read_text(encoding="utf-8"))
            entries = [_SnapshotEntry.from_json(item) for item in data["snapshots"]]
        except (OSError, ValueError, KeyError, TypeError, IndexError):
            entries = None
        if entries is None:
            entries = []
            for path in sorted(self.folder.glob("particles_*.h5")):
                entry = self._entry_from_file(path)
                if entry is not None:
                    entries.append(entry)
        existing = [e for e in entries if (self.out_dir / e.file).is_file()]
        return sorted(existing, key=lambda e: e.index)

    def _entry_from_file(self, path: Path) -> _SnapshotEntry | None:
        match = _SNAPSHOT_PATTERN.match(path.name)
        if match is None:
            return None
        try:
            with h5py.File(path, "r") as file:
                specs = {}
                for name, dataset in file.items():
                    kind = "Scalar" if dataset.ndim == 1 else "Vector"
                    number_type, precision = _XDMF_TYPES[dataset.dtype]
                    specs[name] = (kind, number_type, precision)
                position = file["position"]
                return _SnapshotEntry(
                    index=int(match.group(1)),
                    time=float(file.attrs["time"]),
                    step=int(file.attrs.get("step", -1)),
                    file=f"{_SNAPSHOT_FOLDER}/{path.name}",
                    n=int(position.shape[0]),
                    fields={"position": specs.pop("position"), **specs},
                )
        except (OSError, KeyError):
            return None

    def _delete_unindexed_files(self) -> None:
        kept = {Path(entry.file).name for entry in self._entries}
        for path in self.folder.iterdir():
            stale_temporary = path.name.endswith(".h5.tmp")
            if (_SNAPSHOT_PATTERN.match(path.name) and path.name not in kept) or stale_temporary:
                path.unlink()


# --------------------------------------------------------------------------------------------
# CSV time series
# --------------------------------------------------------------------------------------------


def _format_value(value: float) -> str:
    """Shortest text that reads back to the same float (``repr``); integers stay integers."""
    if isinstance(value, bool | np.bool_):
        return str(int(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    return repr(float(value))


class CsvSeries:
    """A time series written as CSV, one row per :meth:`append`, safe to resume.

    Floats are written with ``repr`` precision (the shortest text that reads back to the same
    float), so the resume cut-off compares exactly with the checkpoint's time. Each row is
    flushed when it is written, so a crash loses at most the row being written.

    Parameters
    ----------
    path
        The CSV file.
    columns
        Column names; the header row.
    resume_time
        Continue an earlier series: rows with ``time_column <= resume_time`` [s] are kept (the
        file is rewritten atomically without the later rows and any damaged last line), and new
        rows are appended after them. If the file does not exist a new one is started. With
        ``None`` the file is (re)created with only the header.
    time_column
        The column compared with ``resume_time``.
    """

    def __init__(
        self,
        path: Path,
        columns: list[str],
        *,
        resume_time: float | None = None,
        time_column: str = "t",
    ) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        if not self.columns:
            raise ValueError(f"CSV series {self.path} needs at least one column")
        bad = [c for c in self.columns if "," in c or "\n" in c or not c]
        if bad:
            raise ValueError(f"CSV column names may not be empty or contain ',': {bad}")
        header = ",".join(self.columns)
        kept: list[str] = []
        if resume_time is not None:
            if time_column not in self.columns:
                raise ValueError(
                    f"time column {time_column!r} is not among the columns {self.columns} of "
                    f"{self.path}"
                )
            kept = self._rows_to_keep(header, self.columns.index(time_column), resume_time)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path, "".join(line + "\n" for line in [header, *kept]))
        self._stream: TextIO | None = open(self.path, "a", encoding="utf-8", newline="")

    def _rows_to_keep(self, header: str, time_index: int, resume_time: float) -> list[str]:
        if not self.path.exists():
            return []
        lines = self.path.read_text(encoding="utf-8").split("\n")
        if lines[0].strip() != header:
            raise ValueError(
                f"cannot resume {self.path}: its header is {lines[0].strip()!r} but this run "
                f"writes {header!r}; delete the file or start without --resume"
            )
        kept = []
        for line in lines[1:]:
            values = line.split(",")
            if len(values) != len(self.columns):
                continue  # blank, or the damaged last line of a crashed run
            try:
                row_time = float(values[time_index])
            except ValueError:
                continue
            if row_time <= resume_time:
                kept.append(line)
        return kept

    def append(self, row: Sequence[float]) -> None:
        """Write one row (one value per column) and flush it."""
        if self._stream is None:
            raise ValueError(f"CSV series {self.path} is closed")
        if len(row) != len(self.columns):
            raise ValueError(
                f"row for {self.path} has {len(row)} values, expected {len(self.columns)} "
                f"({', '.join(self.columns)})"
            )
        self._stream.write(",".join(_format_value(value) for value in row) + "\n")
        self._stream.flush()

    def close(self) -> None:
        """Close the file; further :meth:`append` calls raise."""
        if self._stream is not None:
            self._stream.close()
            self._stream = None

    def __enter__(self) -> CsvSeries:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


# --------------------------------------------------------------------------------------------
# Provenance and logging
# --------------------------------------------------------------------------------------------

_PACKAGE_DISTRIBUTIONS = {
    "numpy": ("numpy",),
    "numba": ("numba",),
    "h5py": ("h5py",),
    "matplotlib": ("matplotlib",),
    "dolfinx": ("fenics-dolfinx", "dolfinx"),
    "mpi4py": ("mpi4py",),
    "sphfsi": ("sphfsi",),
}


def _package_version(module: str, distributions: Sequence[str]) -> str | None:
    """Version from installed metadata, without importing the package (dolfinx is slow)."""
    for distribution in distributions:
        try:
            return importlib.metadata.version(distribution)
        except importlib.metadata.PackageNotFoundError:
            continue
        except Exception:  # damaged metadata must not stop a run
            continue
    loaded = sys.modules.get(module)
    version = getattr(loaded, "__version__", None)
    return str(version) if version is not None else None


def _git(repository: Path, *arguments: str) -> str | None:
    try:
        completed = subprocess.run(
            ["git", "-C", str(repository), *arguments],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return completed.stdout.strip() if completed.returncode == 0 else None


def code_dirty(repository: Path) -> bool | None:
    """Whether tracked files that can change a result differ from the commit (``None`` when
    git cannot tell). ``docs/`` does not count: it holds the committed run outputs
    (docs/runs), the generated report (docs/validation.md, docs/img) and prose, none of which
    a run reads, so regenerating the report between runs does not make the code dirty."""
    status = _git(repository, "status", "--porcelain", "--untracked-files=no", "--", ".",
                  ":(exclude)docs")
    return None if status is None else bool(status)


def provenance(threads: int) -> dict:
    """Describe where and with what a run was made, for ``summary.json``.

    Parameters
    ----------
    threads
        Number of Numba threads the fluid used.

    Returns
    -------
    dict
        ``git_revision`` (commit of the repository holding this package, or ``"unknown"``),
        ``git_dirty`` (:func:`code_dirty`: uncommitted changes to tracked files outside
        docs/; ``None`` if unknown; untracked files
        do not count, since a run's own outputs are untracked until they are committed),
        ``packages`` (name → version, ``None`` if not installed: python, numpy, numba, h5py,
        matplotlib, dolfinx, mpi4py, sphfsi), ``threads``, ``hostname``, ``platform``,
        ``argv`` and ``timestamp_utc`` (ISO 8601).
    """
    repository = Path(__file__).resolve().parent.parent
    revision = _git(repository, "rev-parse", "HEAD")
    dirty = code_dirty(repository) if revision else None
    packages: dict[str, str | None] = {"python": platform.python_version()}
    for module, distributions in _PACKAGE_DISTRIBUTIONS.items():
        packages[module] = _package_version(module, distributions)
    return {
        "git_revision": revision or "unknown",
        "git_dirty": dirty,
        "packages": packages,
        "threads": int(threads),
        "hostname": socket.gethostname(),
        "platform": platform.platform(),
        "argv": list(sys.argv),
        "timestamp_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }


class _StderrHandler(logging.Handler):
    """Log to the current ``sys.stderr`` through ``tqdm.write``, so that log lines appear above
    an active progress bar instead of breaking it."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = self.format(record)
            try:
                from tqdm import tqdm

                tqdm.write(message, file=sys.stderr)
            except ImportError:
                sys.stderr.write(message + "\n")
        except Exception:
            self.handleError(record)


_HANDLER_TAG = "_sphfsi_run_log"


def setup_run_log(out_dir: Path, name: str = "sphfsi") -> logging.Logger:
    """Return the logger ``name``, writing INFO and above to ``out_dir/run.log`` (appended) and
    to stderr.

    Calling it again does not add duplicate handlers; with another ``out_dir`` the file handler
    moves to the new folder. The logger does not propagate to the root logger, so messages are
    not printed twice.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = (out_dir / "run.log").resolve()
    logger = logging.getLogger(name)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    have_stderr = False
    for handler in list(logger.handlers):
        tag = getattr(handler, _HANDLER_TAG, None)
        if tag == "stderr":
            have_stderr = True
        elif tag == "file":
            if isinstance(handler, logging.FileHandler) and Path(handler.baseFilename) == log_path:
                continue
            logger.removeHandler(handler)
            handler.close()
    if not any(getattr(h, _HANDLER_TAG, None) == "file" for h in logger.handlers):
        file_handler = logging.FileHandler(log_path, mode="a", encoding="utf-8")
        file_handler.setFormatter(
            logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
        )
        file_handler.setLevel(logging.INFO)
        setattr(file_handler, _HANDLER_TAG, "file")
        logger.addHandler(file_handler)
    if not have_stderr:
        stderr_handler = _StderrHandler(logging.INFO)
        stderr_handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
        setattr(stderr_handler, _HANDLER_TAG, "stderr")
        logger.addHandler(stderr_handler)
    return logger
