"""Write a reproducible FMU archive: zip_fmu.py OUTPUT STAGE_DIR FILE_LIST.

Entries in the order of FILE_LIST (sorted by the caller), deflate, one fixed timestamp
(1980-01-01 00:00, the zip epoch), permissions 0644 (0755 for binaries/), no directory entries,
no extra fields: the same inputs give the same bytes. Only the standard library is used.
"""

import sys
import zipfile
from pathlib import Path


def main(output: str, stage: str, file_list: str) -> int:
    """Pack the files named in ``file_list`` (paths relative to ``stage``) into ``output``."""
    names = [line for line in Path(file_list).read_text().splitlines() if line]
    with zipfile.ZipFile(output, "w") as archive:
        for name in names:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # Unix, so that the permission bits below are read
            mode = 0o755 if name.startswith("binaries/") else 0o644
            info.external_attr = (0o100000 | mode) << 16
            archive.writestr(info, (Path(stage) / name).read_bytes(), compresslevel=9)
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.stderr.write("usage: zip_fmu.py OUTPUT STAGE_DIR FILE_LIST\n")
        sys.exit(2)
    sys.exit(main(*sys.argv[1:]))
