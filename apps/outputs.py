"""Where the commands write: checked before a run starts, written so a finished run is never lost.

A run that takes minutes must not fail at its last line because its folder is read-only, or
because ``metrics.json`` there holds something that is not a list of records. And a write
interrupted halfway (a full disk, Ctrl-C) must not leave half a file where a good one was:
:func:`write_atomic` writes a temporary file in the same folder and renames it over the
target, which POSIX makes atomic. The file gets the permissions an ordinary ``open(path, "w")``
would give it (``0o666`` less the user's umask), not a temporary file's private ``0o600``.
"""

import json
import os
import secrets
import tempfile
from pathlib import Path

__all__ = ["check_writable", "read_records", "write_atomic", "write_json"]


def check_writable(path):
    """Make sure a file can be written at ``path`` (its folder is created); raise ``ValueError``
    naming it otherwise.

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a folder; give a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=f".{path.name}.", delete=True):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path


def read_records(path):
    """The list of records in the JSON file ``path`` (empty if it does not exist).

    Raises
    ------
    ValueError
        If it is not JSON or not a list, naming the file and what to do.
    """
    path = Path(path)
    if not path.exists():
        return []
    try:
        records = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not a readable JSON file ({exc}); move it away or give another --out") from None
    if not isinstance(records, list):
        raise ValueError(f"{path} holds a JSON {type(records).__name__}, not a list of records; move it away or give "
                         "another --out")
    return records


def write_atomic(path, text):
    """Write ``text`` to ``path`` through a temporary file in the same folder, renamed over it."""
    path = Path(path)
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}.tmp"
        try:                                     # the mode open() uses: the umask applies to it
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path, obj):
    """:func:`write_atomic` of ``obj`` as indented JSON."""
    write_atomic(path, json.dumps(obj, indent=2))
