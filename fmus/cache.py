"""Exported FMUs cached on disk, keyed by the content hash of what they are built from.

An FMU is written as ``<cache>/<modelIdentifier>-<fingerprint[:20]>.fmu``, where the
fingerprint (:func:`hrisim.fmus.export.build_fingerprint`) hashes the generated sources, the
model description, the compiler, its flags and the platform.  The same model therefore
always maps to the same file, which is built once and reused by every later run and
process.  The cache lives in ``$HRISIM_CACHE/fmus`` when ``HRISIM_CACHE`` is set, else in
``~/.cache/hrisim/fmus``; deleting it is always safe.

Loading an FMU runs its native code, so a cached FMU is loaded without the user's trust only
when it is exactly what hrisim exported: the SHA-256 of the file recorded at export
(``<name>.fmu.sha256``) matches, and the directory and both files belong to the user and
cannot be written by others.  A missing or different digest means the FMU is rebuilt; a
directory others can write is not used at all (the FMU is built into a private temporary
directory instead, with a warning).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import pathlib
import shutil
import tempfile
import warnings

from hrisim.core.atomic import write_atomically
from hrisim.core.trust import why_not_private

from .export import build_fingerprint, export_fmu
from .spec import FmuModelSpec

_KEY_LENGTH = 20
_private_dirs: list[pathlib.Path] = []  # used instead of a cache directory others can write


def default_cache_dir() -> pathlib.Path:
    """``$HRISIM_CACHE/fmus``, or ``~/.cache/hrisim/fmus`` when the variable is not set."""
    root = os.environ.get("HRISIM_CACHE")
    base = pathlib.Path(root).expanduser() if root else pathlib.Path.home() / ".cache" / "hrisim"
    return base / "fmus"


def cache_path(spec: FmuModelSpec, cache_dir=None) -> pathlib.Path:
    """Where :func:`cached_fmu` keeps the FMU of ``spec`` (it may not exist yet)."""
    directory = pathlib.Path(cache_dir) if cache_dir is not None else default_cache_dir()
    key = build_fingerprint(spec)[:_KEY_LENGTH]
    return directory / f"{spec.model_identifier}-{key}.fmu"


def cached_fmu(spec: FmuModelSpec, cache_dir=None) -> pathlib.Path:
    """The FMU of ``spec``, exported into the cache on first request.

    Parameters
    ----------
    spec : FmuModelSpec
        The model.
    cache_dir : str or os.PathLike, optional
        The cache directory (default: :func:`default_cache_dir`).

    Returns
    -------
    pathlib.Path
        The cached ``.fmu``; equal specs give the same path, and an existing file is reused
        without rebuilding.

    Raises
    ------
    RuntimeError
        If the FMU has to be built and the compiler fails (see :func:`export_fmu`).
    """
    path = cache_path(spec, cache_dir)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    unsafe = why_not_private(path.parent)
    if unsafe:
        warnings.warn(f"the FMU cache is not used: {unsafe}; building {path.name} in a "
                      "private temporary directory", stacklevel=2)
        path = _private_dir() / path.name
    if is_verified(path):
        return path
    # Build under a name of our own and move it in place in one step: concurrent builders
    # of the same model each write their own file, and readers never see a partial FMU.
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".fmu", dir=path.parent)
    os.close(fd)
    try:
        export_fmu(spec, tmp)
        write_atomically(digest_path(path), _sha256(tmp) + "\n", mode=0o600)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def digest_path(path: pathlib.Path) -> pathlib.Path:
    """The file holding the SHA-256 recorded when the cached FMU ``path`` was exported."""
    return path.with_name(path.name + ".sha256")


def is_verified(path: pathlib.Path) -> bool:
    """Whether the cached FMU ``path`` is the one hrisim exported: its digest matches the
    recorded one, and the directory and both files cannot have been changed by others."""
    record = digest_path(path)
    if not (path.is_file() and record.is_file()):
        return False
    if any(why_not_private(p) for p in (path.parent, path, record)):
        return False
    return record.read_text(encoding="ascii", errors="replace").strip() == _sha256(path)


def _sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _private_dir() -> pathlib.Path:
    """A directory of this process only (mode 0700), removed when the process ends."""
    if not _private_dirs:
        _private_dirs.append(pathlib.Path(tempfile.mkdtemp(prefix=f"hrisim-cache-{os.getpid()}-")))
        atexit.register(shutil.rmtree, _private_dirs[0], ignore_errors=True)
    return _private_dirs[0]
