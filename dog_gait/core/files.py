"""Reading the user's files with a bound on their size, and writing outputs whole or not at all
(no bpy, no engine: every module that reads or writes a file goes through here).

A file that is not a regular file (a device such as ``/dev/zero``, a pipe, a folder) or that is
larger than the bound for its kind is refused before anything is parsed, so a bad path can neither
hang the program nor fill the machine's memory. An output is written to a temporary file beside
it and renamed into place, so a failed run leaves nothing half-written, and nothing at all under
a name other than the one asked for.
"""

from __future__ import annotations

import os
import stat
import tempfile
import tomllib
from pathlib import Path

MB = 1 << 20
# The largest file of each kind that is read; the built-in ones are a few tens of kB.
COURSE_BYTES = 16 * MB
TOML_BYTES = 4 * MB          # rig, gait and bone-map files
BVH_BYTES = 128 * MB         # about ten minutes of a 50-joint clip at 120 fps


class FileError(ValueError):
    """A file that cannot be read or written; the message is one line naming it."""


def check_file(path, what: str, limit: int | None = None) -> int:
    """The size of the regular file ``path``; refused if it is not one (looked at before it is
    opened: opening a pipe would wait for a writer) or is larger than ``limit``. ``what`` names
    the kind of file in messages ("course file", ...)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except (OSError, ValueError) as exc:
        raise FileError(f"{_shown(path)}: cannot read {what} ({getattr(exc, 'strerror', None) or exc})") from None
    if not stat.S_ISREG(info.st_mode):
        raise FileError(f"{_shown(path)}: cannot read {what}: not a regular file")
    if limit is not None and info.st_size > limit:
        raise FileError(f"{_shown(path)}: cannot read {what}: {info.st_size / MB:.1f} MB; a {what} is at most "
                        f"{limit // MB} MB")
    return info.st_size


def exists(path) -> bool:
    """Whether ``path`` names something, where a name too long or with a NUL byte names nothing."""
    try:
        return Path(path).exists()
    except (OSError, ValueError):
        return False


def read_bytes(path, limit: int, what: str) -> bytes:
    """The bytes of the regular file ``path`` (:func:`check_file`), at most ``limit`` of them."""
    check_file(path, what, limit)
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)        # a file that grows as it is read is still bounded
    except OSError as exc:
        raise FileError(f"{_shown(path)}: cannot read {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise FileError(f"{_shown(path)}: cannot read {what}: more than {limit // MB} MB")
    return data


def read_text(path, limit: int, what: str) -> str:
    """:func:`read_bytes` decoded as UTF-8."""
    try:
        return read_bytes(path, limit, what).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileError(f"{_shown(path)}: cannot read {what}: not UTF-8 text ({exc.reason} at byte "
                        f"{exc.start})") from None


def read_toml(path, what: str, error=FileError) -> tuple[bytes, dict]:
    """The bytes of a TOML file (rig, gait or bone map; bounded) and what they hold; any problem
    is an ``error`` (the reader's own error class) of one line."""
    try:
        raw = read_bytes(path, TOML_BYTES, what)
        return raw, tomllib.loads(raw.decode("utf-8"))
    except FileError as exc:
        raise error(str(exc)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, ValueError) as exc:
        # (tomllib raises a plain ValueError for an integer too long to read.)
        raise error(f"{_shown(path)}: not valid TOML ({str(exc).splitlines()[0][:200]})") from None


def _shown(path) -> str:
    """A path for a message: printable, and cut short in the middle."""
    text = str(path)
    if not text.isprintable():
        text = text.encode("unicode_escape").decode("ascii")
    return text if len(text) <= 200 else text[:100] + "..." + text[-97:]


def output_path(path, suffixes: tuple[str, ...], option: str = "-o") -> Path:
    """``path`` checked as an output before any work is done, without making anything: it names
    a file (not a folder) with one of ``suffixes`` (any case), in a folder that exists and can be
    written, and is not a read-only file. Returns it, exactly as given (a link: the file it
    links to)."""
    text = str(path)
    shown = _shown(text)
    if not text:
        raise FileError(f"{option}: give the file to write ({' or '.join(suffixes)})")
    path = Path(text)
    if os.path.basename(text) != path.name or path.suffix.lower() not in suffixes:
        raise FileError(f"{option}: {shown}: the file to write must end in {' or '.join(suffixes)}")
    try:
        if path.is_dir():
            raise FileError(f"{option}: {shown} is a folder; give the file to write in it")
        if path.is_symlink():          # written through, as a link to a file is
            path = path.resolve()
        folder = path.parent
        if not folder.is_dir():
            raise FileError(f"{option}: {shown}: {_shown(folder)} is not a folder" if exists(folder) else
                            f"{option}: {shown}: the folder {_shown(folder)} does not exist")
        if len(os.fsencode(path.name)) > _name_max(folder):
            raise FileError(f"{option}: {shown}: the name is longer than its folder takes")
        if path.is_file() and not os.stat(path).st_mode & stat.S_IWUSR:
            raise FileError(f"{option}: {shown} is read-only; it is not replaced")
        if not os.access(folder, os.W_OK):
            raise FileError(f"{option}: {shown}: the folder {_shown(folder)} cannot be written")
    except FileError:
        raise
    except (OSError, ValueError, RuntimeError) as exc:      # (RuntimeError: a loop of links)
        raise FileError(f"{option}: {shown}: cannot write it ({getattr(exc, 'strerror', None) or exc})") from None
    return path


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def write_atomically(path, write) -> None:
    """Call ``write(handle)`` on a temporary binary file beside ``path``, then rename it to
    ``path``: the file appears whole, under exactly that name, or not at all."""
    path = Path(path)
    try:
        # A short name of its own, so that any name the folder takes for the output fits.
        handle = tempfile.NamedTemporaryFile(dir=path.parent, prefix=".dog_gait-", suffix=".partial", delete=False)
    except (OSError, ValueError) as exc:
        raise FileError(f"{_shown(path)}: cannot write ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        with handle:
            write(handle)
        os.chmod(handle.name, 0o666 & ~_umask())
        os.replace(handle.name, path)
    except OSError as exc:
        Path(handle.name).unlink(missing_ok=True)
        raise FileError(f"{_shown(path)}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
