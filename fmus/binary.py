"""Unzip an FMU and load its shared library, leaving nothing behind when that fails.

The archive is unpacked into ``<tmp>/hrisim-fmu-<pid>-<random>``.  The library is checked
with :func:`hrisim.fmus.elf.library_problem` before it is loaded, the working directory
(which fmpy changes while it loads and does not restore when loading fails) is restored on
every path, and on failure the directory is removed at once.  A directory whose process is
gone (killed before it could clean up) is removed by the next :func:`unpack_dir` of the
same user.
"""

from __future__ import annotations

import os
import pathlib
import re
import shutil
import tempfile

from .elf import library_problem, required_functions
from .inspect import FmuError

_PREFIX = "hrisim-fmu-"
_NAME = re.compile(rf"{_PREFIX}(\d+)-\w+")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_dirs(root=None) -> list[pathlib.Path]:
    """Remove this user's unpacked FMUs whose process no longer runs; returns them."""
    removed = []
    for path in pathlib.Path(root or tempfile.gettempdir()).glob(f"{_PREFIX}*-*"):
        m = _NAME.fullmatch(path.name)
        try:
            mine = path.is_dir() and not path.is_symlink() and path.stat().st_uid == os.getuid()
        except OSError:  # removed meanwhile
            continue
        if m and mine and not _alive(int(m[1])):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def unpack_dir() -> str:
    """A new private directory to unpack an FMU into, named after this process."""
    remove_stale_dirs()
    return tempfile.mkdtemp(prefix=f"{_PREFIX}{os.getpid()}-")


def load_binary(fmu_path, md, interface: str, instance_name: str):
    """Unpack the FMI 2.0 or 3.0 FMU at ``fmu_path`` and load the library of ``interface``.

    Parameters
    ----------
    fmu_path : str or os.PathLike
        The ``.fmu`` file.
    md : fmpy.model_description.ModelDescription
        Its model description.
    interface : {'cs', 'me'}
        Co-Simulation (``fmpy.fmi2.FMU2Slave``, ``fmpy.fmi3.FMU3Slave``) or Model Exchange
        (``FMU2Model``, ``FMU3Model``).
    instance_name : str
        The name the FMU's log calls the instance.

    Returns
    -------
    (fmpy.fmi2.FMU2Slave, FMU2Model, fmpy.fmi3.FMU3Slave or FMU3Model, str)
        The loaded (not instantiated) FMU, and the directory it was unpacked into; the
        caller removes that directory when it frees the library.

    Raises
    ------
    FmuError
        If the library is missing, fails the check of its headers and exported functions,
        or the loader refuses it.  The unpacked directory is removed and the working
        directory is the one of the call.
    """
    import fmpy

    if md.fmiVersion.startswith("3."):
        from fmpy.fmi3 import FMU3Model as Model
        from fmpy.fmi3 import FMU3Slave as Slave
        platform = fmpy.platform_tuple
    else:
        from fmpy.fmi2 import FMU2Model as Model
        from fmpy.fmi2 import FMU2Slave as Slave
        platform = fmpy.platform
    identifier = (md.coSimulation if interface == "cs" else md.modelExchange).modelIdentifier
    member = f"binaries/{platform}/{identifier}{fmpy.sharedLibraryExtension}"
    directory = unpack_dir()
    cwd = os.getcwd()
    try:
        fmpy.extract(str(fmu_path), unzipdir=directory)
        library = pathlib.Path(directory, member)
        if not library.is_file():
            raise FmuError(f"{fmu_path}: no {member} in the archive")
        with open(library, "rb") as f:
            problem = library_problem(f, library.stat().st_size,
                                      required_functions(md.fmiVersion, [interface]))
        if problem:
            raise FmuError(f"{fmu_path}: {member}: {problem}")
        cls = Slave if interface == "cs" else Model
        try:
            fmu = cls(guid=md.guid, unzipDirectory=directory, modelIdentifier=identifier,
                      instanceName=instance_name)
        except Exception as exc:  # fmpy raises bare Exceptions when the loader refuses
            reason = str(exc.__context__ or exc).replace(str(library), "").lstrip(": ")
            raise FmuError(f"{fmu_path}: cannot load {member}: {reason}") from exc
    except BaseException:  # an interrupt too: nothing is left behind
        shutil.rmtree(directory, ignore_errors=True)
        raise
    finally:
        os.chdir(cwd)
    return fmu, directory
