"""An FMU archive checked before anything in it is extracted or parsed.

An FMU is a ZIP file, and a ZIP file's central directory says how much every entry
unpacks to before a byte is inflated. :func:`check_fmu_archive` reads only that directory
and refuses an archive beyond these bounds (Python's :mod:`zipfile`, which fmpy's
``extract`` and ``read_model_description`` use, stops every entry at its declared size and
checks its CRC there, so the declared sizes are what extraction can cost):

- :data:`MAX_ENTRIES` = 10,000 entries. The bundled FMU has 270 (240 of them Eigen
  headers in ``sources/``); a directory of 10,000 entries takes about 10 ms to list.
- :data:`MAX_UNCOMPRESSED_BYTES` = 1 GiB unpacked in all. The bundled FMU unpacks to
  7.4 MB; an FMU with large lookup tables in ``resources/`` may reach hundreds of MB. A
  4.7 MB archive that unpacks to 3 GB is refused before the disk fills.
- :data:`MAX_MODEL_DESCRIPTION_BYTES` = 64 MiB for ``modelDescription.xml``, which is
  parsed whole in memory (fmpy, lxml: several times its size). The bundled FMU's is
  34 KB for 112 variables (about 300 B each), so the limit holds some 200,000
  variables, more than large Modelica exports declare.

The file must be a regular file (:func:`cosim.files.open_regular`: a FIFO or a device is
refused without blocking). Every refusal is a :class:`~cosim.errors.BadFMUError` (bad
input: exit status 2) naming the file and the bound.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from cosim.errors import BadFMUError
from cosim.files import open_regular
from cosim.limits import fmt_bytes

__all__ = [
    "MAX_ENTRIES",
    "MAX_MODEL_DESCRIPTION_BYTES",
    "MAX_UNCOMPRESSED_BYTES",
    "check_fmu_archive",
]

#: Most entries (files and folders) an FMU archive may hold.
MAX_ENTRIES = 10_000
#: Most bytes all entries of an FMU archive may unpack to together.
MAX_UNCOMPRESSED_BYTES = 1 << 30
#: Most bytes ``modelDescription.xml`` may unpack to.
MAX_MODEL_DESCRIPTION_BYTES = 64 << 20


def check_fmu_archive(path: str | Path) -> None:
    """Refuse an FMU file that is not a ZIP archive within the bounds above.

    Raises
    ------
    BadFMUError
        If the file is missing, not a regular file, not a ZIP archive, has more than
        :data:`MAX_ENTRIES` entries, unpacks to more than :data:`MAX_UNCOMPRESSED_BYTES`,
        has no ``modelDescription.xml`` or one over :data:`MAX_MODEL_DESCRIPTION_BYTES`.
    """
    name = str(path)
    with open_regular(path, "FMU file", BadFMUError) as f:
        try:
            with zipfile.ZipFile(f) as zf:
                infos = zf.infolist()
        except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError) as exc:
            raise BadFMUError(f"{name}: not an FMU (not a ZIP archive: {exc})") from None
    if len(infos) > MAX_ENTRIES:
        raise BadFMUError(f"{name}: the archive has {len(infos)} entries; an FMU may have at "
                          f"most {MAX_ENTRIES:,} (cosim.fmu_archive.MAX_ENTRIES)")
    total = sum(i.file_size for i in infos)
    if total > MAX_UNCOMPRESSED_BYTES:
        raise BadFMUError(f"{name}: the archive unpacks to {fmt_bytes(total)}; the limit is "
                          f"{fmt_bytes(MAX_UNCOMPRESSED_BYTES)} "
                          "(cosim.fmu_archive.MAX_UNCOMPRESSED_BYTES)")
    md = [i for i in infos if i.filename == "modelDescription.xml"]
    if not md:
        raise BadFMUError(f"{name}: not an FMU (the archive has no modelDescription.xml)")
    if any(i.file_size > MAX_MODEL_DESCRIPTION_BYTES for i in md):
        size = max(i.file_size for i in md)
        raise BadFMUError(f"{name}: its modelDescription.xml is {fmt_bytes(size)}; the limit is "
                          f"{fmt_bytes(MAX_MODEL_DESCRIPTION_BYTES)} "
                          "(cosim.fmu_archive.MAX_MODEL_DESCRIPTION_BYTES)")
