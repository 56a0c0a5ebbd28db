# SPDX-License-Identifier: GPL-3.0-or-later
"""Output files: checks made before any work starts, and atomic writes."""

import contextlib
import os
import re
import tempfile
from pathlib import Path

# OpenEXR reports a failed write as 'Cannot open image file "<path>". <cause>.'
_QUOTED_PATH = re.compile(r'"[^"]*"\.\s*(?P<cause>.+?)\.?$')


class WriteError(OSError):
    """An output file could not be written; the message names that file and the cause."""

    def __init__(self, path, cause, errno=None):
        super().__init__(f"cannot write {path}: {cause}")
        self.path, self.cause, self.errno = Path(path), cause, errno


def write_error(path, error, temporary=None):
    """A :class:`WriteError` for ``path`` from ``error`` (an ``OSError`` or a writer's
    ``RuntimeError``), in the words of the file the user asked for, not of its temporary."""
    if isinstance(error, WriteError):
        cause = error.cause
    elif isinstance(error, OSError) and error.strerror:
        cause = error.strerror
    else:
        message = str(error)
        match = _QUOTED_PATH.search(message)
        cause = match.group("cause") if match else message.replace(str(temporary), str(path))
    return WriteError(path, cause, getattr(error, "errno", None))


def check_output_path(path, *, overwrite=False, param="--out", suffixes=None):
    """Refuse an output path that cannot be written, before anything is computed.

    Raises ``ValueError`` naming ``param`` when the folder is missing or read-only, the file
    exists and ``overwrite`` is false, or the suffix is not one of ``suffixes``.
    Returns the path as a ``Path``.
    """
    path = Path(path)
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{param}={str(path)!r}: the file name must end in one of {', '.join(suffixes)}")
    folder = path.parent if str(path.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{param}={str(path)!r}: {str(folder)!r} is a file, not a folder")
    if not folder.is_dir():
        raise ValueError(f"{param}={str(path)!r}: the folder {str(folder)!r} does not exist")
    try:  # a real file, not os.access: root passes that check in read-only places such as /sys
        probe = temporary_next_to(path)
    except OSError as error:
        raise ValueError(f"{param}={str(path)!r}: the folder {str(folder)!r} is not writable "
                         f"({error.strerror})") from None
    probe.unlink()
    if path.is_dir():
        raise ValueError(f"{param}={str(path)!r}: is a folder, not a file")
    if path.exists() and not overwrite:
        raise ValueError(f"{param}={str(path)!r}: the file exists; pass --overwrite to replace it")
    return path


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_next_to(path):
    """A new empty file in the folder of ``path`` (same suffix, hidden name), with the mode a
    new file gets. The temporary name keeps the suffix, so writers that pick a format by suffix
    still work."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent or ".")
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; the result should look like any new file
    return Path(tmp)


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path next to ``path``; on success rename it over ``path``.

    On any error the temporary file is removed and an existing ``path`` is left untouched; a
    failure to write (``OSError``, or a writer's ``RuntimeError`` that names the file, as
    OpenEXR's do) comes out as a :class:`WriteError` naming ``path``.
    """
    path = Path(path)
    tmp = None
    try:
        tmp = temporary_next_to(path)
        yield tmp
        os.replace(tmp, path)
    except (OSError, RuntimeError) as error:
        _remove(tmp)
        if isinstance(error, OSError) or str(tmp) in str(error):  # not, e.g., a bad header
            raise write_error(path, error, tmp) from error
        raise
    except BaseException:
        _remove(tmp)
        raise


def _remove(path):
    if path is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
