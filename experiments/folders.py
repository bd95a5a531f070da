"""Output folders: the one rule of every command that writes a folder, and whole-file writes.

A command writes only into a folder that is new, empty, or written by auvtrack: each entry in it
(a file or a folder; hidden names aside) is recorded in the folder's manifest, :data:`MANIFEST`,
or is itself a folder with a manifest (another command's output, such as ``results/benchmark``
inside ``results/``). Any other folder is refused before anything is written, naming what is in
the way, and nothing in it is read, overwritten or removed. An entry is recorded *before* it is
written, so a write that is interrupted leaves nothing the folder does not know as its own.

Each file is written whole (:func:`replacing`, :func:`write_atomic`): into a temporary file in
the same folder, flushed to disk, then renamed over the target, which POSIX makes atomic; an
interrupted write (a full disk, Ctrl-C) leaves the old file or the new one, never half of one.
"""

import contextlib
import json
import os
import secrets
import tempfile
from pathlib import Path

__all__ = ["OutputFolder", "MANIFEST", "as_folder", "foreign_entries", "recorded_entries", "replacing", "write_atomic"]

#: The manifest's file name in each output folder (hidden: it is not one of the results).
MANIFEST = ".auvtrack-output.json"


class OutputFolder:
    """An output folder that auvtrack owns (the module docstring's rule), created if new.

    ``folder / name`` is the path at which the command is about to write the entry ``name``
    (a file or a sub-folder), recorded in the manifest first; ``root`` (a Path) is the folder itself.

    Parameters
    ----------
    path : str or Path
        The folder (``--out``).
    command : str
        The command that writes it (recorded beside each entry).
    what : str
        What the command's folder is, for the refusal ("an auvtrack output folder").
    adopt : bool
        The caller recognised the folder as its own by other means (a campaign's ``spec.toml``):
        if it has no manifest (it was written before folders had one), the entries it holds are
        recorded as the command's, not refused.

    Raises
    ------
    ValueError
        If ``path`` is a file, cannot be written, or holds an entry no auvtrack command wrote
        (each named, with what to do).
    """

    def __init__(self, path, command, what="an auvtrack output folder", adopt=False):
        self.root, self.command = Path(path), command
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"--out {self.root}: exists and is not a folder; give a folder")
        self.entries = self._read_manifest()
        foreign = self.foreign()
        if adopt and not (self.root / MANIFEST).exists():
            self.entries.update({name: command for name in foreign})
            foreign = []
        if foreign:
            shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
            raise ValueError(f"--out {self.root} is not empty and is not {what}: it holds {shown}, which no auvtrack "
                             f"command wrote there (its {MANIFEST} does not list them); give an empty or new folder, "
                             "or move those away")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self.root, prefix=".auvtrack-probe."):
                pass                                     # a file can be written here, before any work
            if not (self.root / MANIFEST).is_file() or self._read_manifest() != self.entries:
                self._save()
        except OSError as exc:
            raise ValueError(f"--out {self.root}: cannot write there ({exc.strerror or exc})") from None

    def _read_manifest(self):
        return recorded_entries(self.root)

    def _save(self):
        write_atomic(self.root / MANIFEST, json.dumps(
            {"about": "the entries of this folder that auvtrack wrote, and the command of each; an auvtrack "
                      "command writes only into a folder whose every entry is listed here",
             "entries": dict(sorted(self.entries.items()))}, indent=2) + "\n")

    def foreign(self):
        """The visible entries of the folder that no auvtrack command wrote, sorted.

        Returns
        -------
        list of str
        """
        return foreign_entries(self.root, self.entries)

    def __truediv__(self, name):
        name = str(name)
        top = Path(name).parts[0]
        if top not in self.entries:
            self.entries[top] = self.command
            self._save()
        return self.root / name

    def __repr__(self):
        return f"OutputFolder({str(self.root)!r}, {self.command!r})"


def recorded_entries(path):
    """The entries a folder's manifest records as auvtrack's, ``{name: command}``, read only
    (none if it has no manifest, or one that does not read).

    Parameters
    ----------
    path : str or Path
        The folder.

    Returns
    -------
    dict
    """
    try:
        data = json.loads((Path(path) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return {}                       # none, or unreadable: nothing in the folder is known as ours
    entries = data.get("entries") if isinstance(data, dict) else None
    return {str(k): str(v) for k, v in entries.items()} if isinstance(entries, dict) else {}


def foreign_entries(path, entries=None):
    """The visible entries of a folder that no auvtrack command wrote, sorted: neither recorded
    in ``entries`` (default: what its manifest records, :func:`recorded_entries`) nor folders
    with a manifest of their own. Nothing is written.

    Parameters
    ----------
    path : str or Path
        The folder.
    entries : dict, optional
        The entries known as auvtrack's.

    Returns
    -------
    list of str
    """
    root = Path(path)
    entries = recorded_entries(root) if entries is None else entries
    if not root.is_dir():
        return []
    return sorted(p.name for p in root.iterdir() if not p.name.startswith(".")
                  and p.name not in entries and not (p.is_dir() and (p / MANIFEST).is_file()))


def as_folder(out):
    """``out`` itself if it is an :class:`OutputFolder` (so that what is written in it is
    recorded), else ``Path(out)``: for functions that write into a folder they are given.

    Parameters
    ----------
    out : OutputFolder, str or Path

    Returns
    -------
    OutputFolder or Path
    """
    return out if isinstance(out, OutputFolder) else Path(out)


@contextlib.contextmanager
def replacing(path):
    """A temporary path beside ``path`` (the same suffix) for a writer to write; renamed over
    ``path`` once the block ends and the file is on disk, removed if the block raises.

    Parameters
    ----------
    path : str or Path
        The file to write whole.

    Yields
    ------
    Path
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb") as fh:                 # on disk before the rename makes it count
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path, text):
    """Write ``text`` to ``path`` whole (:func:`replacing`), with the permissions ``open(path, "w")``
    would give it (``0o666`` less the user's umask), not a temporary file's private ``0o600``.

    Parameters
    ----------
    path : str or Path
    text : str
    """
    with replacing(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
