"""The run folder: the one door through which every command writes its outputs and reads them back.

A command's output folder (``--out DIR``) is a :class:`RunFolder`.  Before anything is computed,
:meth:`RunFolder.check` refuses an unusable folder in one line (exists and is not a folder, not
empty without ``--force``/``--resume``, not writable: it writes and removes a probe file and
leaves nothing behind).  :meth:`RunFolder.open` then holds the folder's lock
(:class:`~.store.FolderLock`), removes temporary files a killed write left, and writes
``meta.json`` at once with ``complete = false``: a run that dies leaves a folder that says so.
Every file goes through this class, atomically (:mod:`hovercraft_jax.util.io`): CSV through the
one CSV writer (:func:`csv_text`, values by :func:`fmt_value`), NPZ, JSON, text, the resolved
``study.toml``, and the figures (:meth:`RunFolder.figure_path`, recorded by :meth:`RunFolder.finish`,
which sets ``complete = true``).

``meta.json`` of every kind (:data:`KINDS`) holds: ``kind``; ``complete``; the ``command`` as run
(argv); ``started`` and ``finished`` (UTC, ISO 8601); the ``warnings`` the run printed; the
``cpu`` model; the provenance of :func:`~hovercraft_jax.util.provenance.environment` (versions,
devices, precision ``x64``, git commit); ``inputs`` (the SHA-256 of every file the run read, when
given); ``outputs`` and ``figures`` (the files written); then the command's own fields.

:func:`load_run` reads any run folder back as a typed :class:`Run` (its kind, its
:class:`RunMeta`, its files), which the report and the cluster executor build on.
"""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import math
import os
import platform
import shutil
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..util.io import atomic_write_bytes, atomic_write_text
from ..util.provenance import environment
from .folder_lock import LOCK_FILE, FolderLock, RunFolderError
from .parse import Study, load_study, to_toml

__all__ = [
    "KINDS",
    "META_FILE",
    "STUDY_FILE",
    "LOCK_FILE",
    "RunFolderError",
    "FolderLock",
    "input_hashes",
    "fmt_value",
    "csv_text",
    "table_text",
    "json_ready",
    "utc_now",
    "cpu_model",
    "RunFolder",
    "RunMeta",
    "Run",
    "load_run",
    "run_kind",
]

#: the kinds of run folder, one per command that writes one
KINDS = (
    "sweep",
    "theorem6",
    "worst-case",
    "tail",
    "tune",
    "replay",
    "calibrate",
    "simulate",
    "bench",
    "sensitivity",
    "certify",
)
META_FILE = "meta.json"
STUDY_FILE = "study.toml"
#: names that may be in a folder without making it "not empty"
_ALWAYS_KEEP = (LOCK_FILE,)
#: the file that marks each kind in a folder whose meta.json predates ``kind`` (first match wins)
_SIGNATURE = (
    ("theorem6.json", "theorem6"),
    ("worstcase.csv", "worst-case"),
    ("tail.csv", "tail"),
    ("candidates.csv", "tune"),
    ("replay.json", "replay"),
    ("calibration.json", "calibrate"),
    ("trajectory.csv", "simulate"),
    ("benchmarks.json", "bench"),
    ("sensitivity.csv", "sensitivity"),
    ("certify.json", "certify"),
    ("summary.csv", "sweep"),
)


# ----------------------------------------------------------------------------- values and tables


def fmt_value(v: Any) -> str:
    """The text of a value in a CSV file: a float as the shortest text that reads back to it in its
    own dtype (``repr`` of a Python float, ``str`` of a NumPy float32), anything else as ``str``."""
    if isinstance(v, float):
        return repr(float(v))
    return str(v)


def csv_text(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """The one CSV writer: ``header``, then each row's values by :func:`fmt_value` (``\\n`` line ends)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(header))
    for row in rows:
        w.writerow([fmt_value(v) for v in row])
    return buf.getvalue()


def table_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV of dict ``rows`` (the first row's keys are the columns; empty text without rows)."""
    if not rows:
        return ""
    header = list(rows[0])
    return csv_text(header, ([r[k] for k in header] for r in rows))


def json_ready(v: Any) -> Any:
    """``v`` with NumPy scalars and arrays, tuples, paths and frozen dataclasses turned into JSON
    values (a non-finite float stays a float: ``json`` writes it as ``NaN``/``Infinity``)."""
    if is_dataclass(v) and not isinstance(v, type):
        return {f.name: json_ready(getattr(v, f.name)) for f in fields(v)}
    if isinstance(v, Mapping):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_ready(x) for x in v]
    if isinstance(v, np.ndarray):
        return json_ready(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    return v


def utc_now() -> str:
    """The time now in UTC, ISO 8601 to the second (``2026-12-23T17:30:00Z``)."""
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def cpu_model() -> str:
    """The CPU model (``model name`` of ``/proc/cpuinfo``; ``platform.processor()`` elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.partition(":")[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# ----------------------------------------------------------------------------- the lock, input hashes


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def input_hashes(files: Mapping[str, Path]) -> dict[str, dict[str, str | None]]:
    """``meta.json``'s ``inputs``: label (the path as the study writes it) -> ``{"path"``: the file,
    absolute; ``"sha256"``: its SHA-256 (None if unreadable)``}`` for the files of
    :func:`~.parse.input_files`."""
    return {k: {"path": str(p.absolute()), "sha256": _sha256(p)} for k, p in sorted(files.items())}


# ----------------------------------------------------------------------------- writing


class RunFolder:
    """The output folder ``path`` of a run of ``kind`` (one of :data:`KINDS`).

    Example::

        folder = RunFolder(args.out, "tail")
        folder.check(force=args.force)          # before any work: one line if unusable
        with folder.open(command=argv, inputs=files) as run:
            run.write_study(study)
            run.write_table("tail.csv", rows)
            run.finish(figures=[...], seed=seed)
    """

    def __init__(self, path: str | os.PathLike[str], kind: str) -> None:
        if kind not in KINDS:
            raise ValueError(f"kind = {kind!r}: allowed is one of {', '.join(KINDS)}")
        self.path = Path(path)
        self.kind = kind
        self.meta: dict[str, Any] = {}
        #: the CPU model and :func:`~hovercraft_jax.util.provenance.environment` of the run (set by :meth:`open`)
        self.provenance: dict[str, Any] = {}
        self.outputs: list[str] = []
        self._warnings: list[str] = []

    # -- before the run

    def check(
        self, *, force: bool = False, resume: bool = False, resumable: bool = False, keep: tuple[str, ...] = ()
    ) -> None:
        """Refuse an unusable folder before anything is computed (:class:`RunFolderError`, one line):
        it exists and is not a folder; it is not empty (names in ``keep`` aside) unless ``force`` or
        ``resume``; ``resume`` without an earlier run's ``study.toml``; it cannot be written (a probe
        file is written, fsynced and removed, and folders it created removed: nothing is left).
        ``resumable``: the command has ``--resume`` (the message offers it)."""
        out = self.path
        if resume and force:
            raise RunFolderError(
                "--resume and --force: allowed is one of them (continue the run in DIR, or replace it)"
            )
        if out.exists() and not out.is_dir():
            raise RunFolderError(f"--out = {str(out)!r}: exists and is not a folder; allowed is a new or empty folder")
        keep = (*keep, *_ALWAYS_KEEP)
        if out.exists() and any(p.name not in keep for p in out.iterdir()) and not (resume or force):
            more = "add --resume to continue the run in it or " if resumable else ""
            raise RunFolderError(
                f"--out = {str(out)!r}: the folder is not empty; allowed is a new or empty folder, "
                f"or {more}--force to replace its results"
            )
        if resume and not (out / STUDY_FILE).exists():
            raise RunFolderError(
                f"--out = {str(out)!r}: holds no study.toml, so there is nothing to --resume; allowed "
                "is the folder of an earlier run"
            )
        probe = out if out.exists() else next((p for p in out.absolute().parents if p.exists()), Path("."))
        if not probe.is_dir():
            raise RunFolderError(
                f"--out = {str(out)!r}: {str(probe)!r} is not a folder; allowed is a path inside a writable folder"
            )
        if not os.access(probe, os.W_OK | os.X_OK):
            raise RunFolderError(
                f"--out = {str(out)!r}: {str(probe)!r} is not writable; allowed is a path inside a writable folder"
            )
        self._probe_write()

    def _probe_write(self) -> None:
        out = self.path
        created: Path | None = None
        for parent in [out, *out.absolute().parents]:
            if parent.exists():
                break
            created = parent
        probe = out / f".probe-{os.getpid()}"
        try:
            out.mkdir(parents=True, exist_ok=True)
            fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            try:
                os.write(fd, b"probe\n")
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as exc:
            raise RunFolderError(
                f"--out = {str(out)!r}: cannot write there ({exc.strerror or exc}); allowed is a path inside a "
                "writable folder"
            ) from None
        finally:
            try:
                probe.unlink(missing_ok=True)
            except OSError:
                pass
            if created is not None:
                shutil.rmtree(created, ignore_errors=True)

    # -- the run

    @contextmanager
    def open(
        self,
        *,
        command: Sequence[str],
        inputs: Mapping[str, Path] | None = None,
        clear: Sequence[str] = (),
        **fields_: Any,
    ) -> Iterator[RunFolder]:
        """Hold the folder for a run: take its lock, remove temporary files of a killed write and the
        names in ``clear`` (an earlier run's outputs that this run may not rewrite), and write
        ``meta.json`` with ``complete = false``, the ``command`` (argv), ``started``, the CPU model,
        the provenance, ``inputs`` (label -> file: their SHA-256) and ``fields_``.  Warnings shown
        while the folder is held are recorded in ``meta.json`` (and still shown).  Leaving the block
        without :meth:`finish` leaves ``complete = false``."""
        with FolderLock(self.path):
            for tmp in self.path.rglob(".*.tmp"):
                if tmp.is_file():
                    tmp.unlink(missing_ok=True)
            for name in clear:
                old = self.path / name
                if old.is_dir() and not old.is_symlink():
                    shutil.rmtree(old)
                else:
                    old.unlink(missing_ok=True)
            self.provenance = {"cpu": cpu_model(), **environment()}
            self.meta = {
                "kind": self.kind,
                "complete": False,
                "command": list(command),
                "started": utc_now(),
                "finished": None,
                "warnings": [],
                **self.provenance,
            }
            if inputs is not None:
                self.meta["inputs"] = input_hashes(inputs)
            self.meta.update(json_ready(fields_))
            self._write_meta()
            with self._recording_warnings():
                yield self

    @contextmanager
    def _recording_warnings(self) -> Iterator[None]:
        previous = warnings.showwarning

        def show(message: Any, category: Any, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
            self._warnings.append(str(message))
            previous(message, category, filename, lineno, file, line)

        show.one_line = getattr(previous, "one_line", False)  # type: ignore[attr-defined]
        warnings.showwarning = show
        try:
            yield
        finally:
            warnings.showwarning = previous

    def record(self, **fields_: Any) -> None:
        """Add ``fields_`` to ``meta.json`` (rewritten atomically)."""
        self.meta.update(json_ready(fields_))
        self._write_meta()

    def finish(self, *, figures: Sequence[str | Path] | None = (), **fields_: Any) -> None:
        """Mark the run complete: ``fields_`` and the ``figures`` written (names in the folder; None:
        the run had no figure stage) into ``meta.json``, with ``finished`` (UTC), the ``outputs``
        written and ``complete = true``."""
        names = None if figures is None else [Path(f).name for f in figures]
        self.meta.update(json_ready(fields_))
        self.meta.update(figures=names, outputs=list(self.outputs), finished=utc_now(), complete=True)
        self._write_meta()

    def _write_meta(self) -> None:
        self.meta["warnings"] = list(self._warnings)
        atomic_write_text(self.path / META_FILE, json.dumps(self.meta, indent=2) + "\n")

    # -- files

    def file(self, name: str) -> Path:
        """The path of file ``name`` in the folder (nothing is written)."""
        return self.path / name

    def figure_path(self, name: str) -> Path:
        """Where to draw figure ``name`` (a ``.png`` in the folder; record it with :meth:`finish`)."""
        return self.path / name

    def _wrote(self, name: str) -> Path:
        if name not in self.outputs:
            self.outputs.append(name)
        return self.path / name

    def write_text(self, name: str, text: str) -> Path:
        """Write ``text`` to ``name`` (atomically); returns its path."""
        path = self._wrote(name)
        atomic_write_text(path, text)
        return path

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write ``data`` to ``name`` (atomically); returns its path."""
        path = self._wrote(name)
        atomic_write_bytes(path, data)
        return path

    def write_csv(self, name: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> Path:
        """Write a CSV file (:func:`csv_text`)."""
        return self.write_text(name, csv_text(header, rows))

    def write_table(self, name: str, rows: Sequence[Mapping[str, Any]]) -> Path:
        """Write dict ``rows`` as CSV (:func:`table_text`)."""
        return self.write_text(name, table_text(rows))

    def write_json(self, name: str, value: Any, *, indent: int = 2) -> Path:
        """Write ``value`` (:func:`json_ready`) as indented JSON."""
        return self.write_text(name, json.dumps(json_ready(value), indent=indent) + "\n")

    def write_npz(self, name: str, arrays: Mapping[str, np.ndarray]) -> Path:
        """Write ``arrays`` as a compressed NPZ file."""
        return self.write_bytes(name, npz_bytes(arrays))

    def write_study(self, study: Study, extra: str = "") -> Path:
        """Write the resolved study (and ``extra`` TOML text: an analysis' resolved table) to ``study.toml``."""
        return self.write_text(STUDY_FILE, to_toml(study) + extra)


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """The bytes of a compressed NPZ file holding ``arrays``."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


# ----------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class RunMeta:
    """The common part of a folder's ``meta.json`` (:class:`RunFolder`); ``fields``: the command's own
    fields and the provenance.  Folders written before a field existed read it as None (``command``,
    ``started``, ``finished``, ``cpu``) or empty (``warnings``)."""

    kind: str
    complete: bool
    command: tuple[str, ...] | None
    started: str | None
    finished: str | None
    warnings: tuple[str, ...]
    cpu: str | None
    x64: bool | None
    git_commit: str | None
    figures: tuple[str, ...]
    fields: Mapping[str, Any] = field(repr=False)


@dataclass(frozen=True)
class Run:
    """A run folder read back (:func:`load_run`): its ``path``, ``kind``, ``meta`` and the names of its
    ``files`` (sorted, relative, subfolders' files included); the readers below open them."""

    path: Path
    kind: str
    meta: RunMeta
    files: tuple[str, ...]

    def _path(self, name: str) -> Path:
        if name not in self.files:
            raise RunFolderError(f"{self.path / name}: no such file; allowed is one of {', '.join(self.files)}")
        return self.path / name

    def text(self, name: str) -> str:
        """The text of file ``name``."""
        try:
            return self._path(name).read_text(encoding="utf-8")
        except (OSError, ValueError) as exc:
            raise RunFolderError(f"{self.path / name}: unreadable ({exc})") from None

    def table(self, name: str) -> list[dict[str, str]]:
        """The rows of CSV file ``name`` (column -> text, as written)."""
        try:
            return list(csv.DictReader(io.StringIO(self.text(name))))
        except csv.Error as exc:
            raise RunFolderError(f"{self.path / name}: unreadable ({exc}); allowed is the CSV a run writes") from None

    def json(self, name: str) -> Any:
        """The content of JSON file ``name``."""
        try:
            return json.loads(self.text(name))
        except ValueError as exc:
            raise RunFolderError(f"{self.path / name}: unreadable ({exc}); allowed is the JSON a run writes") from None

    def arrays(self, name: str) -> dict[str, np.ndarray]:
        """The arrays of NPZ file ``name``."""
        try:
            with np.load(self._path(name)) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise RunFolderError(f"{self.path / name}: unreadable ({exc}); allowed is the NPZ a run writes") from None

    def study_text(self) -> str | None:
        """The text of the resolved ``study.toml`` (None: the kind has none)."""
        return self.text(STUDY_FILE) if STUDY_FILE in self.files else None

    def study(self) -> Study:
        """The resolved study (:class:`~.parse.Study`) of ``study.toml``."""
        return load_study(self._path(STUDY_FILE))


def run_kind(path: str | os.PathLike[str], meta: Mapping[str, Any] | None = None) -> str:
    """The kind of the run folder ``path``: ``meta.json``'s ``kind``, or for a folder written before
    it was recorded, the kind its files show (:class:`RunFolderError` if none)."""
    path = Path(path)
    kind = (meta or {}).get("kind")
    if kind in KINDS:
        return str(kind)
    if kind is not None:
        raise RunFolderError(f"{path / META_FILE}: kind = {kind!r}: allowed is one of {', '.join(KINDS)}")
    for name, k in _SIGNATURE:
        if (path / name).is_file():
            return k
    raise RunFolderError(
        f"{path}: no file of a run folder here; allowed is the --out folder of a hovercraft-mc command"
    )


def _read_meta(path: Path) -> dict[str, Any]:
    file = path / META_FILE
    try:
        meta = json.loads(file.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{file}: no such file; allowed is the --out folder of a hovercraft-mc command") from None
    except (OSError, ValueError, RecursionError) as exc:
        raise RunFolderError(f"{file}: unreadable ({exc}); allowed is the meta.json a run writes") from None
    if not isinstance(meta, dict):
        raise RunFolderError(f"{file}: {type(meta).__name__}: allowed is the JSON object a run writes")
    return meta


def _opt_str(v: Any) -> str | None:
    return v if isinstance(v, str) else None


def _own_files(path: Path, top: Path | None = None) -> Iterator[str]:
    """The files of the run in ``path`` (relative to it): its subfolders' too, except those of a
    nested run folder (one with its own ``meta.json``, e.g. a worst-case variant); hidden files and
    ``meta.json`` left out."""
    top = path if top is None else top
    for p in sorted(path.iterdir()):
        if p.name.startswith("."):
            continue
        if p.is_dir():
            if not (p / META_FILE).is_file():
                yield from _own_files(p, top)
        elif p.is_file() and p != top / META_FILE:
            yield str(p.relative_to(top))


def load_run(path: str | os.PathLike[str]) -> Run:
    """Read the run folder ``path`` (any kind): :class:`RunFolderError` in one line when it is no run
    folder or its ``meta.json`` is missing or malformed.  An older sweep's or search's ``meta.json``
    without ``complete`` reads as complete when its figures were recorded.

    ```pycon
    >>> from pathlib import Path
    >>> import hovercraft_jax
    >>> from hovercraft_jax.study import load_run
    >>> run = load_run(Path(hovercraft_jax.__file__).parents[1] / "results" / "radius")
    >>> run.kind, run.table("summary.csv")[0]["reference.radius"]
    ('sweep', '0.8')

    ```
    """
    path = Path(path)
    if not path.is_dir():
        raise RunFolderError(f"{path}: no such folder; allowed is the --out folder of a hovercraft-mc command")
    meta = _read_meta(path)
    kind = run_kind(path, meta)
    files = tuple(sorted(_own_files(path)))
    command = meta.get("command")
    figures = meta.get("figures") or ()
    x64 = meta.get("x64")
    run_meta = RunMeta(
        kind=kind,
        complete=bool(meta.get("complete", True)),
        command=tuple(command) if isinstance(command, list) else None,
        started=_opt_str(meta.get("started")),
        finished=_opt_str(meta.get("finished")),
        warnings=tuple(str(w) for w in meta.get("warnings") or ()),
        cpu=_opt_str(meta.get("cpu")),
        x64=x64 if isinstance(x64, bool) else None,
        git_commit=_opt_str(meta.get("git_commit")),
        figures=tuple(str(f) for f in figures if isinstance(f, str)),
        fields={k: v for k, v in meta.items() if not (isinstance(v, float) and math.isnan(v))},
    )
    return Run(path=path, kind=kind, meta=run_meta, files=files)
