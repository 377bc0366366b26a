"""Where a command may write, checked before any work starts.

A file that exists is replaced only if it is dvf's own output of the very same job
(the same scene, sweep or fit, made by the same code) or the user said so
(``--overwrite``, or ``--restart`` for a sweep). dvf's bookkeeping (a sweep's parts
folder and what is in it, lock files, the temporary files of a write) and a
command's own inputs are never outputs. Each refusal is an
:class:`~dvf.errors.InputError` naming the option and the file.
"""

import os
from pathlib import Path

from .errors import InputError

#: the suffix of a sweep's parts folder (``OUT.parts``) and of an output's lock
PARTS_SUFFIX, LOCK_SUFFIX = ".parts", ".lock"


def bookkeeping(path):
    """What of dvf's bookkeeping ``path`` names ('' if none)."""
    p = Path(os.path.abspath(path))
    if any(part.endswith(PARTS_SUFFIX) for part in p.parts[:-1]):
        return "is inside a sweep's parts folder (dvf's journal and manifest live there)"
    if p.name.endswith(PARTS_SUFFIX):
        return "is the name of a sweep's parts folder"
    if p.name.endswith(LOCK_SUFFIX):
        return "is the name of an output's lock file"
    if p.name.startswith(".") and p.name.endswith(".part"):
        return "is the name of a temporary file of a write in progress"
    return ""


def read_dataset_facts(path):
    """``(attrs, variable names)`` of the netCDF file at ``path``, or None where it is not
    one dvf can read (not netCDF, truncated)."""
    import xarray as xr

    from . import store

    try:
        with store.NETCDF_LOCK, xr.open_dataset(path) as ds:
            return dict(ds.attrs), set(ds.variables)
    except Exception:  # not netCDF, truncated, unreadable: not a dvf output
        return None


def describe(facts):
    """What a file holds, in a few words, from :func:`read_dataset_facts`."""
    if facts is None:
        return "a file that is not a dvf dataset"
    attrs = facts[0]
    title = attrs.get("title") if isinstance(attrs.get("title"), str) else "a netCDF dataset"
    sha = attrs.get("sweep_sha256") or attrs.get("scene_sha256")
    return f"{title!s}" + (f" (SHA-256 {str(sha)[:12]}...)" if sha else "") + (
        "" if "dvf_version" in attrs else ", not made by dvf")


#: the longest file name dvf writes (a write's temporary name adds about 15 bytes)
NAME_MAX = 240


def _probe(folder, option):
    """Refuse a folder that does not take new files (``/proc``, ``/sys``, a full or
    read-only file system), by making and removing one there."""
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".dvf-probe.", dir=folder)
    except OSError as err:
        raise InputError(option, f"folder {folder} does not take new files "
                         f"({err.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def check_path(path, option="-o", inputs=()):
    """Refuse an output path that cannot be written, or must not be.

    Refused: a name ending in a path separator, dvf's bookkeeping
    (:func:`bookkeeping`), anything at ``path`` that is not a regular file (a folder,
    FIFO, device or symbolic link: writing would replace it), a missing or read-only
    folder, and any of ``inputs``.
    """
    text = str(path)
    if text.endswith(("/", os.sep)):
        raise InputError(option, f"{text} ends in a path separator; give a file name")
    path = Path(path)
    if len(os.fsencode(path.name)) > NAME_MAX:
        raise InputError(option, f"the name {path.name[:40]}... is longer than {NAME_MAX} "
                         "bytes")
    why = bookkeeping(path)
    if why:
        raise InputError(option, f"{path} {why}; give another name")
    if path.is_symlink():
        raise InputError(option, f"{path} is a symbolic link; give the file it points to, "
                         "or another name")
    if path.is_dir():
        raise InputError(option, f"{path} is a directory; give a file name")
    if path.exists() and not path.is_file():
        raise InputError(option, f"{path} exists and is not a regular file (a FIFO or a "
                         "device): dvf writes a new file and renames it into place")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(option, f"folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(option, f"folder {folder} is not writable")
    _probe(folder, option)
    for given in inputs:
        same = (path.exists() and Path(given).exists() and os.path.samefile(path, given)) \
            or os.path.abspath(path) == os.path.abspath(given)
        if same:
            raise InputError(option, f"{path} is the input {given}: an output never "
                             "overwrites an input")
    return path


def claim(path, same_job, option="-o", inputs=(), overwrite=False, flag="--overwrite"):
    """:func:`check_path`, and where ``path`` exists: replace it only if ``overwrite``
    or ``same_job(attrs, names)`` says it is dvf's output of this very job; otherwise
    refuse, naming what the file holds."""
    path = check_path(path, option, inputs)
    if path.exists() and not overwrite:
        facts = read_dataset_facts(path)
        if facts is None or not same_job(*facts):
            raise InputError(option, f"{path} exists and holds {describe(facts)}, not this "
                             f"job's output: give another name, or {flag} to replace it")
    return path


def first_line_is(path, line):
    """Whether the text file at ``path`` begins with the line ``line`` (how a folder's
    own report or demo is recognised: by the marker it wrote first)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.readline().rstrip("\n") == line
    except OSError:
        return False


def claim_folder(folder, names, owned, option="-o", inputs=(), overwrite=False,
                 flag="--overwrite"):
    """A folder a command writes the files ``names`` into: refuse a path that is not a
    folder, dvf's bookkeeping, and a folder holding any of the command's ``inputs``
    under one of ``names``; where such files exist, replace them only if ``overwrite``
    or ``owned(path)`` says each is this job's own."""
    folder = Path(folder)
    why = bookkeeping(folder)
    if why:
        raise InputError(option, f"{folder} {why}; give another name")
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise InputError(option, f"{folder} exists and is not a folder")
    parent = folder.parent if str(folder.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(option, f"folder {parent} does not exist")
    if not folder.exists():
        return folder
    if not os.access(folder, os.W_OK):
        raise InputError(option, f"folder {folder} is not writable")
    for name in names:
        path = folder / name
        for given in inputs:
            if Path(given).exists() and path.exists() and os.path.samefile(path, given):
                raise InputError(option, f"{path} is the input {given}: an output never "
                                 "overwrites an input")
        if path.exists() and not overwrite and not owned(path):
            raise InputError(option, f"{path} exists and is not this job's own output: "
                             f"give another folder, or {flag} to replace it")
    return folder
