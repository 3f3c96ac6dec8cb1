"""Check an FMU's shared library before it is loaded.

Loading a truncated library maps pages that are not in the file, and the first touch of one
kills the process with SIGBUS; a library built for another machine, or a file that is not a
library at all, fails inside the loader.  :func:`library_problem` reads the ELF headers with
pyelftools instead and says what is wrong: the file is not ELF (or is a Windows or macOS
binary), its class, byte order or machine differ from the running interpreter's, a header
table or segment ends past the end of the file, or it does not export the FMI functions
that fmpy binds when it loads it.
"""

from __future__ import annotations

import functools
import inspect
import itertools
import os
import sys
from typing import BinaryIO

from elftools.common.exceptions import ELFError
from elftools.construct.core import ConstructError
from elftools.elf.elffile import ELFFile

_MAGIC = b"\x7fELF"
_FOREIGN = {b"MZ": "a Windows DLL", b"\xcf\xfa\xed\xfe": "a macOS (Mach-O) library",
            b"\xce\xfa\xed\xfe": "a macOS (Mach-O) library",
            b"\xca\xfe\xba\xbe": "a macOS universal binary"}
_SHOWN_MISSING = 5


def required_functions(fmi_version: str, interfaces) -> list[str]:
    """The functions fmpy binds when it loads a library for ``interfaces`` ('cs', 'me').

    fmpy looks every ``fmi2*`` (or ``fmi3*``) method of its FMU class up in the library and
    fails if one is missing, so these are the functions the library must export.
    """
    if fmi_version.startswith("3."):
        from fmpy.fmi3 import FMU3Model as Model
        from fmpy.fmi3 import FMU3Slave as Slave
        prefix = "fmi3"
    else:
        from fmpy.fmi2 import FMU2Model as Model
        from fmpy.fmi2 import FMU2Slave as Slave
        prefix = "fmi2"
    names: set[str] = set()
    for interface in interfaces:
        cls = Slave if interface == "cs" else Model
        names.update(n for n, _ in inspect.getmembers(cls) if n.startswith(prefix))
    return sorted(names)


@functools.cache
def _host() -> tuple[str, str, str] | None:
    """(class, byte order, machine) of the running interpreter, or None if it is not ELF."""
    try:
        with open(os.path.realpath(sys.executable), "rb") as f:
            if f.read(4) != _MAGIC:
                return None
            f.seek(0)
            header = ELFFile(f).header
    except (OSError, ELFError, ConstructError):
        return None
    return header.e_ident.EI_CLASS, header.e_ident.EI_DATA, header.e_machine


def library_problem(stream: BinaryIO, size: int, required=()) -> str | None:
    """What keeps this shared library from loading safely here, or None if nothing does.

    Parameters
    ----------
    stream : binary file object
        The library, seekable, positioned anywhere.
    size : int
        The length of the file in bytes.
    required : iterable of str
        Function names the library must export (see :func:`required_functions`).

    Returns
    -------
    str or None
        A sentence such as ``"truncated: segment 1 (PT_LOAD) ends at byte 25025 but the
        file has 24372 bytes"``.  None also when the running platform is not ELF (the
        check does not apply there).
    """
    host = _host()
    if host is None:
        return None
    stream.seek(0)
    start = stream.read(16)
    if not start.startswith(_MAGIC):
        kind = next((k for magic, k in _FOREIGN.items() if start.startswith(magic)), None)
        return f"not a library for this platform: it is {kind}" if kind else \
            f"not a shared library: the file starts with {start[:12]!r}, not an ELF header"
    try:
        elf = ELFFile(stream)
        return _header_problem(elf, host, size) or _symbol_problem(elf, required)
    except (ELFError, ConstructError) as exc:
        return f"corrupt or truncated ELF file ({size} bytes): {exc}"


def _header_problem(elf: ELFFile, host, size: int) -> str | None:
    h = elf.header
    found = (h.e_ident.EI_CLASS, h.e_ident.EI_DATA, h.e_machine)
    if found != host:
        return (f"built for another machine: {', '.join(map(str, found))}; this one is "
                f"{', '.join(map(str, host))}")
    if h.e_type != "ET_DYN":
        return f"an ELF file of type {h.e_type}, not a shared library (ET_DYN)"
    tables = [("its program header table", h.e_phoff + h.e_phnum * h.e_phentsize),
              ("its section header table", h.e_shoff + h.e_shnum * h.e_shentsize)]
    segments = ((f"segment {i} ({s['p_type']})", s["p_offset"] + s["p_filesz"])
                for i, s in enumerate(elf.iter_segments()))  # read once the tables are in
    for what, end in itertools.chain(tables, segments):
        if end > size:
            return f"truncated: {what} ends at byte {end} but the file has {size} bytes"
    return None


def _symbol_problem(elf: ELFFile, required) -> str | None:
    required = list(required)
    if not required:
        return None
    dynamic = next((s for s in elf.iter_segments() if s["p_type"] == "PT_DYNAMIC"), None)
    if dynamic is None:
        return "has no dynamic section, so it exports no functions"
    defined = {s.name for s in dynamic.iter_symbols() if s["st_shndx"] != "SHN_UNDEF"}
    missing = [name for name in required if name not in defined]
    if not missing:
        return None
    shown = ", ".join(missing[:_SHOWN_MISSING]) + (
        f" and {len(missing) - _SHOWN_MISSING} more" if len(missing) > _SHOWN_MISSING else "")
    return f"does not export {len(missing)} of the {len(required)} FMI functions it needs: " \
        f"{shown}"
