"""Output directories that never lose data and are never left half-written.

``run`` and ``report`` write through :class:`OutputDirectory`: the target is checked
before any work starts (it may exist only as an earlier output of the same command,
recognised by the type *and content* of every entry), everything is written into a hidden
temporary sibling, and that sibling replaces the target only when all of it is written. On
failure or Ctrl-C the sibling and any parent directories created for it are removed, so
nothing is left behind. ``sweep``, which resumes in place, checks its target with the same
:func:`check_target` and writes its journal row by row.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from testbed.errors import BadInputError

__all__ = ["OutputDirectory", "check_target", "is_previous_report_entry", "is_previous_run_entry"]

#: The longest directory name accepted (most file systems allow 255 bytes).
MAX_NAME_BYTES = 200


def _is_json_object_with(path: Path, keys: tuple[str, ...]) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and all(k in data for k in keys)


def _starts_with(path: Path, magic: bytes) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(len(magic)) == magic
    except OSError:
        return False


def is_previous_run_entry(entry: Path) -> bool:
    """Whether ``entry`` is something ``testbed run`` writes: checked by type and content.

    ``summary.json`` (a JSON object with ``scenario`` and ``pass``), ``record.npz`` (a zip
    archive) and ``*.rrd`` (a Rerun file, magic ``RRF``), each a regular file, not a link.
    """
    if entry.is_symlink() or not entry.is_file():
        return False
    if entry.name == "summary.json":
        return _is_json_object_with(entry, ("scenario", "pass"))
    if entry.name == "record.npz":
        return _starts_with(entry, b"PK\x03\x04")
    if entry.suffix == ".rrd":
        return _starts_with(entry, b"RRF")
    return False


def check_target(target: Path, flag: str, replaceable: Callable[[Path], bool]) -> None:
    """Refuse ``target`` unless it is absent or holds only replaceable entries.

    Raises
    ------
    BadInputError
        ``target`` is a file or a link, holds an entry ``replaceable`` refuses, has a name
        that is too long, or no existing parent of it can be written.
    """
    t = Path(target)
    if len(t.name.encode()) > MAX_NAME_BYTES:
        raise BadInputError(f"{flag}: {t}: the directory name is longer than "
                            f"{MAX_NAME_BYTES} bytes")
    if t.is_symlink() or (t.exists() and not t.is_dir()):
        raise BadInputError(f"{flag}: {t} exists and is not a directory")
    if t.is_dir():
        foreign = sorted(p.name for p in t.iterdir() if not replaceable(p))
        if foreign:
            more = ", ..." if len(foreign) > 3 else ""
            raise BadInputError(
                f"{flag}: {t} exists and holds entries that are not an earlier output "
                f"of this command ({', '.join(foreign[:3])}{more}); choose another "
                "directory")
    existing = next((p for p in [t.parent, *t.parent.parents] if p.exists()), Path("."))
    if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
        raise BadInputError(f"{flag}: {t}: cannot write in {existing}")


def is_previous_report_entry(entry: Path) -> bool:
    """Whether ``entry`` is something ``testbed report`` writes: ``report.md`` or a PNG
    figure, each a regular file whose content is what its name says."""
    if entry.is_symlink() or not entry.is_file():
        return False
    if entry.name == "report.md":
        return _starts_with(entry, b"# ")
    return entry.suffix == ".png" and _starts_with(entry, b"\x89PNG")


class OutputDirectory:
    """A target directory, written through a temporary sibling (a context manager).

    Parameters
    ----------
    target : Path
        The directory the user asked for.
    flag : str
        How the user named it (``"--out"``), for error messages.
    replaceable : callable
        ``replaceable(entry) -> bool``: whether an entry of an existing target is an
        earlier output that may be replaced; any other entry refuses the target.

    Raises
    ------
    BadInputError
        At construction: the target is a file, holds foreign entries, has a name that is
        too long, or its parent cannot be written.

    Examples
    --------
    >>> with OutputDirectory(Path("runs/paper"), "--out", is_previous_run_entry) as tmp:
    ...     (tmp / "summary.json").write_text("{}")  # doctest: +SKIP
    """

    def __init__(self, target: Path, flag: str, replaceable: Callable[[Path], bool]) -> None:
        self.target = Path(target)
        self.flag = flag
        check_target(self.target, flag, replaceable)
        self._tmp: Path | None = None
        self._created: list[Path] = []

    def __enter__(self) -> Path:
        parent = self.target.parent
        missing = [p for p in [parent, *parent.parents] if not p.exists()]
        try:
            for p in reversed(missing):
                p.mkdir()
                self._created.append(p)
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        except OSError as exc:
            self._remove_created()
            raise BadInputError(f"{self.flag}: {self.target}: cannot create: "
                                f"{exc.strerror}") from None
        os.chmod(self._tmp, 0o777 & ~_umask())  # as mkdir would, not mkdtemp's 0700
        return self._tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self._tmp is not None
        if exc_type is None:
            try:
                if self.target.exists():
                    shutil.rmtree(self.target)
                os.replace(self._tmp, self.target)
                return
            except OSError as err:
                shutil.rmtree(self._tmp, ignore_errors=True)
                raise BadInputError(f"{self.flag}: {self.target}: cannot write: "
                                    f"{err.strerror}") from None
        shutil.rmtree(self._tmp, ignore_errors=True)
        self._remove_created()

    def _remove_created(self) -> None:
        for p in reversed(self._created):
            try:
                p.rmdir()
            except OSError:
                break


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
