"""The Python side of ``fmu_src/tests/fmi_wire.cpp``: FMU instances driven through a subprocess.

``WireSlave`` has the methods of :class:`fmi_harness.Slave` / :class:`fmi3_harness.Slave3` that
the version-independent probes use (``fuzz_probe.py``), with the same statuses and log records, but
every call crosses a pipe to ``fmi_wire`` (the driver compiled for the library's platform), so the
probes run against a binary this Python cannot load: the aarch64-linux library under
``qemu-aarch64``. One ``WireSession`` (one driver process) serves every instance of a run.
"""

from __future__ import annotations

import struct
import subprocess
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from fmi_harness import INPUTS, OK, OUTPUTS, STATUS_NAMES, LogRecord
from fmpy import read_model_description


def _bits(x: float) -> str:
    return struct.pack(">d", float(x)).hex()


def _unbits(s: str) -> float:
    return struct.unpack(">d", bytes.fromhex(s))[0]


def _hex(data: bytes) -> str:
    return data.hex() if data else "-"


class WireSession:
    """One driver process: ``command`` is e.g. ``[qemu-aarch64, -L, sysroot, fmi_wire]``."""

    def __init__(self, command: Sequence[str], fmi_version: str, library: Path | str):
        major = "3" if fmi_version == "3.0" else "2"
        self.proc = subprocess.Popen([*command, major, str(library)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, bufsize=1)
        self._next_id = 0

    def new_id(self) -> int:
        self._next_id += 1
        return self._next_id

    def request(self, line: str) -> tuple[list[LogRecord], list[str]]:
        """Send one request; return the records it logged and the reply's tokens."""
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        records: list[LogRecord] = []
        while True:
            reply = self.proc.stdout.readline()
            if not reply:
                raise RuntimeError(f"fmi_wire died ({self.proc.poll()}) on request {line[:80]!r}")
            if reply.startswith("L "):
                _, status, category, message = reply.split()
                records.append(LogRecord(instance="", status=int(status),
                                         category=bytes.fromhex(category).decode()
                                         if category != "-" else "",
                                         message=bytes.fromhex(message).decode("utf-8", "replace")
                                         if message != "-" else ""))
            elif reply.startswith("= "):
                return records, reply[2:].split()
            else:
                raise RuntimeError(f"fmi_wire: unexpected line {reply[:80]!r}")

    def close(self) -> int:
        """End the driver (it frees nothing more and unloads the library); its exit status."""
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        return self.proc.wait(timeout=60)


class WireSlave:
    """One instance in a :class:`WireSession`, with the probes' view of ``Slave``/``Slave3``."""

    def __init__(self, session: WireSession, unzip_dir: Path | str, instance_name: str = "auv"):
        self.session = session
        self.md = read_model_description(str(unzip_dir))
        self.fmi_version = self.md.fmiVersion
        self.name = instance_name
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.kind = {v.name: v.type for v in self.md.modelVariables}
        self.log: list[LogRecord] = []
        self.id = session.new_id()
        self._freed = False

    def _call(self, line: str) -> list[str]:
        records, reply = self.session.request(line)
        self.log.extend(records)
        return reply

    def _status(self, line: str) -> int:
        return int(self._call(line)[0])

    def messages_since(self, n: int) -> list[str]:
        return [r.message for r in self.log[n:]]

    # -- life cycle

    def instantiate(self, guid: str | None = None, logging_on: bool = True) -> bool:
        token = (guid or self.md.guid).encode()
        return self._call(f"I {self.id} {_hex(self.name.encode())} {_hex(token)} "
                          f"{1 if logging_on else 0}") == ["1"]

    def setup(self, start: float = 0.0, stop: float | None = None) -> int:
        return self._status(f"X {self.id} {_bits(start)} {0 if stop is None else 1} "
                            f"{_bits(0.0 if stop is None else stop)}")

    def enter_init(self) -> int:
        return self._status(f"E {self.id}")

    def exit_init(self) -> int:
        return self._status(f"Q {self.id}")

    def initialize(self, values: Mapping[str, float | bool] | None = None, start: float = 0.0,
                   stop: float | None = None) -> None:
        for what, status in (("setup", self.setup(start, stop)), ("enter", self.enter_init()),
                             ("set", self.set(values or {})), ("exit", self.exit_init())):
            if status != OK:
                raise RuntimeError(f"initialization ({what}) returned {STATUS_NAMES[status]}: "
                                   f"{self.messages_since(0)}")

    def terminate(self) -> int:
        return self._status(f"T {self.id}")

    def reset(self) -> int:
        return self._status(f"R {self.id}")

    @property
    def c(self) -> int:
        """The instance's handle in the driver, as a number (0: none), like ``Slave.c``."""
        return int(self._call(f"H {self.id}")[0], 16)

    @c.setter
    def c(self, handle: int | None) -> None:
        """Make the driver call through ``handle`` (a stale or foreign one too)."""
        self._call(f"W {self.id} {handle or 0:x}")

    def free_instance(self) -> int:
        """FreeInstance only; return the handle, now stale (``Slave.free_instance``)."""
        handle = self.c
        self._call(f"K {self.id}")
        return handle

    def free(self) -> None:
        if not self._freed:
            self._call(f"F {self.id}")
            self._freed = True

    # -- values

    def refs(self, names: Iterable[str | int]) -> list[int]:
        return [n if isinstance(n, int) else self.vr[n] for n in names]

    def set_real(self, names: Sequence[str | int], values: Sequence[float]) -> int:
        vr = self.refs(names)
        return self._status(f"S {self.id} {len(vr)} {' '.join(map(str, vr))} "
                            f"{' '.join(_bits(v) for v in values)}")

    def set_boolean(self, names: Sequence[str | int], values: Sequence[bool]) -> int:
        vr = self.refs(names)
        return self._status(f"B {self.id} {len(vr)} {' '.join(map(str, vr))} "
                            f"{' '.join('1' if v else '0' for v in values)}")

    def set(self, values: Mapping[str, float | bool]) -> int:
        reals = {k: v for k, v in values.items() if self.kind[k] in ("Real", "Float64")}
        bools = {k: v for k, v in values.items() if self.kind[k] == "Boolean"}
        status = OK
        if reals:
            status = max(status, self.set_real(list(reals), [float(v) for v in reals.values()]))
        if bools:
            status = max(status, self.set_boolean(list(bools), [bool(v) for v in bools.values()]))
        return status

    def get_real_status(self, names: Sequence[str | int]) -> tuple[int, np.ndarray]:
        vr = self.refs(names)
        reply = self._call(f"G {self.id} {len(vr)} {' '.join(map(str, vr))}")
        return int(reply[0]), np.array([_unbits(x) for x in reply[1:]], dtype=float)

    def get_real(self, names: Sequence[str | int]) -> np.ndarray:
        status, values = self.get_real_status(names)
        if status != OK:
            raise RuntimeError(f"get returned {STATUS_NAMES[status]}: {self.log[-3:]}")
        return values

    def outputs(self) -> np.ndarray:
        return self.get_real(OUTPUTS)

    # -- stepping

    def do_step(self, t: float, h: float) -> int:
        return self._status(f"D {self.id} {_bits(t)} {_bits(h)}")

    def set_inputs(self, tau: Sequence[float], speed: float = 0.0, direction: float = 0.0) -> int:
        return self.set_real(INPUTS, [*tau, speed, direction])

    # -- FMU state

    def snapshot(self) -> bytes:
        """Serialized current state (get, serialize, free); raise if the FMU refuses."""
        reply = self._call(f"P {self.id}")
        if int(reply[0]) != OK:
            raise RuntimeError(f"getting the FMU state returned {STATUS_NAMES[int(reply[0])]}")
        return b"" if reply[1] == "-" else bytes.fromhex(reply[1])

    def restore(self, blob: bytes) -> int:
        """Deserialize ``blob`` and set it as the current state; worst status."""
        return self._status(f"U {self.id} {_hex(blob)}")
