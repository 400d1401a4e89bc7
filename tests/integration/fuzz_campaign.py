"""A seeded fuzz campaign against the scenario loader, the CLI and the recording reader.

Scenario cases: a committed scenario with 1-3 random mutations (key deletions, insertions,
type swaps, extreme numbers, deep nesting, ragged or string lists), written as TOML, then
``load_scenario`` and ``auv-cosim run --duration 0.02`` (in process). Recording cases: a
real recording with one damage (byte flips, truncation, chunk records swapped, duplicated
or dropped, a byte of a metadata, schema, channel or attachment record changed, a metadata
value rewritten with consistent lengths), then ``read_run`` and ``auv-cosim replay``.

Live server cases (``fuzz_live.py``): hostile clients, one after the other, against one
live server serving a synthetic run (raw bytes, random subprotocols and origins, invalid
frames, oversized messages, clients that vanish or stop reading).

Every outcome must be success or a one-line error with the documented exit status (2 for
bad input or a damaged file, 1 for a run that failed or a verification that missed), never
a traceback, within :data:`CASE_TIME_LIMIT_S` (a hang guard, not a speed target). A file
``read_run`` accepts must give back the original run or, with status "truncated", a
prefix of it: damage is either reported or harmless, never silently wrong data.

Run it stand-alone for a bigger campaign::

    python tests/integration/fuzz_campaign.py --scenarios 500 --recordings 230 --live 300 --seed 1
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import math
import os
import struct
import sys
import tempfile
import time
import tomllib
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "results" / "scenarios").glob("*.toml"))

#: Wall time one case may take before it counts as a hang [s] (cases take ~0.1 s).
CASE_TIME_LIMIT_S = 10.0

EXTREMES: tuple[Any, ...] = (
    0, -1, -0.0, 1e-9, 1e-300, 5e-324, 1e30, 3.8e240, 1.7976931348623157e308, math.inf,
    -math.inf, math.nan, 2**63 - 1, -(2**63), 10**6, 10**9, 1000000000,
)
#: Keys a hostile user might add, with a plausible value (then often mutated further).
INSERTS: tuple[tuple[str, Any], ...] = (
    ("duration", 100.0), ("h", 0.01), ("seed", 3), ("trajectory.laps", 2),
    ("trajectory.geometry.side", 600.0), ("trajectory.geometry.legs", 5),
    ("trajectory.geometry.leg_length", 500.0), ("trajectory.geometry.spacing", 100.0),
    ("trajectory.geometry.length", 800.0), ("trajectory.geometry.width", 400.0),
    ("trajectory.geometry.depth_max", 50.0), ("trajectory.geometry.vertical_radius", 200.0),
    ("controller.options.initial_capacity", 64), ("controller.options.max_rules", 500),
    ("controller.options.F_max", [3e3, 3e3, 3e3, 2e3, 5e3, 5e3]),
    ("controller.options.K_d", [2e4, 2e4, 2e4, 3e5, 3e5, 3e5]),
    ("controller.options.gamma_w", 1000.0), ("controller.options.robust", "tanh"),
    ("controller.options.lam", 0.1), ("start.eta0", [0.0, 0.0, 10.0, 0.0, 0.0, 0.0]),
    ("start.nu0", [2.0, 0.0, 0.0, 0.0, 0.0, 0.0]), ("current.speed_kn", 0.5),
    ("current.direction_deg", 50.0), ("bogus", 1), ("trajectory.geometry.bogus", 1.0),
    ("controller.options.bogus", True), ("start.bogus", 0),
)

_LIST_INSERTS = [kv for kv in INSERTS if isinstance(kv[1], list)]


@dataclass(frozen=True)
class Deep:
    """A value nested ``depth`` lists deep (written as text: no recursion here)."""

    depth: int
    leaf: str = "1.0"


@dataclass
class Tally:
    """Outcomes of a campaign by kind; ``bad`` lists the violations (must stay empty)."""

    outcomes: Counter[str] = field(default_factory=Counter)
    bad: list[str] = field(default_factory=list)
    slowest: float = 0.0

    def add(self, kind: str, elapsed: float) -> None:
        self.outcomes[kind] += 1
        self.slowest = max(self.slowest, elapsed)
        if elapsed > CASE_TIME_LIMIT_S:
            self.bad.append(f"{kind}: took {elapsed:.1f} s")


# -- TOML writing (the mutated data need not be valid for the loader, only TOML) ------------


def _toml_value(v: Any) -> str:
    if isinstance(v, Deep):
        return "[" * v.depth + v.leaf + "]" * v.depth
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(max(-(2**63), min(2**63 - 1, v)))
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(data: dict[str, Any]) -> str:
    """Write nested dicts as TOML: scalars first, then one [table] per sub-dict."""
    lines: list[str] = []

    def table(prefix: str, d: dict[str, Any]) -> None:
        subs = []
        for k, v in d.items():
            if isinstance(v, dict) and v:
                subs.append((k, v))
            else:
                lines.append(f'"{k}" = {_toml_value(v)}')
        for k, v in subs:
            name = f"{prefix}.{k}" if prefix else k
            lines.append(f"[{name}]")
            table(name, v)

    table("", data)
    return "\n".join(lines) + "\n"


# -- scenario mutations ------------------------------------------------------------------


def _leaves(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out: list[tuple[str, ...]] = []
    for k, v in d.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out.extend(_leaves(v, (*prefix, k)))
    return out


def _get(d: dict[str, Any], path: tuple[str, ...]) -> Any:
    for k in path:
        d = d[k]
    return d


def _set(d: dict[str, Any], path: tuple[str, ...], value: Any) -> None:
    for k in path[:-1]:
        nxt = d.get(k)
        if not isinstance(nxt, dict):
            nxt = d[k] = {}
        d = nxt
    d[path[-1]] = value


def _random_value(rng: np.random.Generator) -> Any:
    pick = int(rng.integers(0, 11))
    if pick == 0:
        return "text"
    if pick == 1:
        return bool(rng.integers(0, 2))
    if pick == 2:
        return [1.0, [2.0, 3.0]]  # ragged
    if pick == 3:
        return ["a", "b", "c"]
    if pick == 4:
        return {"x": 1.0}
    if pick == 5:
        return Deep(int(rng.choice([3, 65, 200, 500, 1000])))
    if pick == 6:
        return [[1.0] * 6 for _ in range(6)]
    if pick == 7:
        return []
    return EXTREMES[int(rng.integers(0, len(EXTREMES)))]


def mutate(data: dict[str, Any], rng: np.random.Generator) -> tuple[dict[str, Any], str]:
    """Return a mutated deep copy of a scenario's data and the kinds of mutation applied."""
    d = copy.deepcopy(data)
    kinds = []
    for _ in range(int(rng.integers(1, 4))):
        op = int(rng.integers(0, 6))
        leaves = _leaves(d)
        lists = [p for p in leaves if isinstance(_get(d, p), list) and _get(d, p)]
        if op == 5 and not lists:  # give the scenario a list to damage
            key, value = _LIST_INSERTS[int(rng.integers(0, len(_LIST_INSERTS)))]
            _set(d, tuple(key.split(".")), copy.deepcopy(value))
            lists = [tuple(key.split("."))]
        if op == 0 and leaves:  # delete a key
            path = leaves[int(rng.integers(0, len(leaves)))]
            parent = d
            for k in path[:-1]:
                parent = parent[k]
            del parent[path[-1]]
            kinds.append("delete")
        elif op == 1:  # insert a key (a real one or junk)
            key, value = INSERTS[int(rng.integers(0, len(INSERTS)))]
            _set(d, tuple(key.split(".")), copy.deepcopy(value))
            kinds.append("insert")
        elif op == 2 and leaves:  # type swap of an existing value
            path = leaves[int(rng.integers(0, len(leaves)))]
            _set(d, path, _random_value(rng))
            kinds.append("swap")
        elif op == 3:  # an extreme number at an existing or inserted numeric key
            key, _ = INSERTS[int(rng.integers(0, len(INSERTS)))]
            _set(d, tuple(key.split(".")), EXTREMES[int(rng.integers(0, len(EXTREMES)))])
            kinds.append("extreme")
        elif op == 5:  # an extreme number or a wrong type inside a list
            items = _get(d, lists[int(rng.integers(0, len(lists)))])
            items[int(rng.integers(0, len(items)))] = _random_value(rng)
            kinds.append("list_element")
        else:  # deep nesting anywhere
            key, _ = INSERTS[int(rng.integers(0, len(INSERTS)))]
            _set(d, tuple(key.split(".")), Deep(int(rng.choice([2, 3, 65, 500, 1000]))))
            kinds.append("deep")
    return d, "+".join(kinds)


def _one_line_error(stderr: str) -> bool:
    lines = stderr.splitlines()
    return len(lines) == 1 and lines[0].startswith("auv-cosim: ") and "Traceback" not in stderr


def _cli(argv: list[str]) -> tuple[int, str, str]:
    """Run ``auv-cosim`` in this process; an escaping exception is a traceback (re-raised)."""
    from cosim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _guard(tally: Tally, label: str, fn: Callable[[], str]) -> None:
    """Run one check; record its outcome kind, or the traceback as a violation."""
    t0 = time.perf_counter()
    try:
        kind = fn()
    except Exception:  # noqa: BLE001 - anything escaping is exactly what we hunt
        kind = "traceback"
        tally.bad.append(f"{label}: {traceback.format_exc(limit=-3)}")
    tally.add(kind, time.perf_counter() - t0)


def scenario_campaign(n: int, seed: int, workdir: Path, cli_every: int = 1) -> Tally:
    """Mutate scenarios ``n`` times; check ``load_scenario`` and ``run --duration 0.02``."""
    from cosim.errors import ScenarioError
    from cosim.scenario import load_scenario

    rng = np.random.default_rng(seed)
    bases = [tomllib.loads(p.read_text()) for p in SCENARIOS]
    tally = Tally()
    for i in range(n):
        data, kinds = mutate(bases[i % len(bases)], rng)
        path = workdir / f"case{i}.toml"
        path.write_text(to_toml(data))
        label = f"scenario case {i} ({kinds}): {path.read_text()[:300]!r}"

        def load(path: Path = path, label: str = label) -> str:
            try:
                load_scenario(path)
            except ScenarioError as exc:
                msg = str(exc)
                if "\n" in msg or ":" not in msg:
                    tally.bad.append(f"{label}: not a one-line keyed message: {msg!r}")
                return "load: refused"
            return "load: ok"

        _guard(tally, label, load)
        if i % cli_every:
            continue

        def run(path: Path = path, label: str = label) -> str:
            rc, _out, err = _cli(["run", str(path), "--duration", "0.02"])
            if rc not in (0, 1, 2) or (rc and not _one_line_error(err)):
                tally.bad.append(f"{label}: run exit {rc}, stderr {err!r}")
            return f"run: exit {rc}"

        _guard(tally, label, run)
    return tally


# -- recording damage ----------------------------------------------------------------------


def records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of every top-level record of an MCAP file (magic excluded)."""
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        op, length = struct.unpack_from("<BQ", data, pos)
        end = pos + 9 + length
        if end > len(data):
            break
        out.append((op, pos, end))
        if op == 2:
            break
        pos = end
    return out


def _metadata_rewrite(data: bytes, rec: tuple[int, int, int], rng: np.random.Generator) -> bytes:
    """Rewrite one value of a metadata record with consistent lengths (a hostile editor)."""
    _op, start, end = rec
    body = data[start + 9 : end]
    (n,) = struct.unpack_from("<I", body, 0)
    name = body[4 : 4 + n]
    pos = 4 + n + 4
    items = []
    while pos < len(body):
        (kl,) = struct.unpack_from("<I", body, pos)
        k = body[pos + 4 : pos + 4 + kl]
        pos += 4 + kl
        (vl,) = struct.unpack_from("<I", body, pos)
        v = body[pos + 4 : pos + 4 + vl]
        pos += 4 + vl
        items.append([k, v])
    if not items:
        return data
    j = int(rng.integers(0, len(items)))
    items[j][1] = rng.choice([b"completed", b"0.02", b"1e-09", b"", b"x" * 40, b"999999"])

    def s(b: bytes) -> bytes:
        return struct.pack("<I", len(b)) + b

    inner = b"".join(s(k) + s(v) for k, v in items)
    content = s(name) + struct.pack("<I", len(inner)) + inner
    return data[:start] + struct.pack("<BQ", 12, len(content)) + content + data[end:]


def damage(data: bytes, rng: np.random.Generator) -> tuple[bytes, str]:
    """Return a damaged copy of an MCAP file and the kind of damage."""
    recs = records(data)
    chunks = [r for r in recs if r[0] == 6]
    by_op = {op: [r for r in recs if r[0] == op] for op in (3, 4, 9, 12)}
    kind = str(rng.choice(["flip", "flip", "truncate", "chunk_swap", "chunk_dup", "chunk_drop",
                           "meta_byte", "meta_rewrite", "schema_channel_byte",
                           "attachment_byte"]))
    b = bytearray(data)

    def flip_in(start: int, end: int) -> None:
        i = int(rng.integers(start, end))
        b[i] ^= int(rng.integers(1, 256))

    if kind == "flip":
        for _ in range(int(rng.integers(1, 5))):
            flip_in(0, len(b))
    elif kind == "truncate":
        del b[int(rng.integers(0, len(b))) :]
    elif kind in ("chunk_swap", "chunk_dup", "chunk_drop") and len(chunks) >= 2:
        i, j = sorted(rng.choice(len(chunks), 2, replace=False).tolist())
        (_, a0, a1), (_, b0, b1) = chunks[i], chunks[j]
        if kind == "chunk_swap":
            b = bytearray(data[:a0] + data[b0:b1] + data[a1:b0] + data[a0:a1] + data[b1:])
        elif kind == "chunk_dup":
            b = bytearray(data[:a1] + data[a0:a1] + data[a1:])
        else:
            b = bytearray(data[:a0] + data[a1:])
    elif kind == "meta_byte":
        _, s, e = by_op[12][int(rng.integers(0, len(by_op[12])))]
        flip_in(s + 9, e)
    elif kind == "meta_rewrite":
        rec = by_op[12][int(rng.integers(0, len(by_op[12])))]
        b = bytearray(_metadata_rewrite(data, rec, rng))
    elif kind == "schema_channel_byte":
        pool = by_op[3] + by_op[4]
        _, s, e = pool[int(rng.integers(0, len(pool)))]
        flip_in(s + 9, e)
    elif kind == "attachment_byte":
        _, s, e = by_op[9][int(rng.integers(0, len(by_op[9])))]
        flip_in(s + 9, e)
    return bytes(b), kind


def same_prefix(back: Any, orig: Any) -> str:
    """'' if ``back`` is ``orig`` or (status "truncated") a prefix of it, else what differs."""
    n = back.t.size
    if n > orig.t.size or not np.array_equal(back.t, orig.t[:n]):
        return "sample times differ from the original's"
    if any(orig.fields.get(k) != v for k, v in back.fields.items()) or (
        n and back.fields != orig.fields
    ):
        return "fields differ"
    for topic, arr in back.signals.items():
        if not np.array_equal(arr, orig.signals[topic][:n], equal_nan=True):
            return f"values of {topic} differ"
    if any(orig.metadata.get(k) != v for k, v in back.metadata.items()) or (
        back.status != "truncated" and back.metadata != orig.metadata
    ):
        diff = sorted(k for k, v in back.metadata.items() if orig.metadata.get(k) != v)
        return f"metadata differ ({diff or 'records missing'})"
    if back.status != "truncated":
        if n != orig.t.size or back.status != orig.status or back.events != orig.events:
            return f"status {back.status!r} with {n} of {orig.t.size} samples"
    return ""


def recording_campaign(n: int, seed: int, originals: list[Path], workdir: Path,
                       verify_every: int = 5) -> Tally:
    """Damage the recordings ``n`` times; check ``read_run`` and ``auv-cosim replay``."""
    from cosim.errors import RecordingError
    from cosim.recording import read_run

    rng = np.random.default_rng(seed)
    sources = [(p.read_bytes(), read_run(p, recover=False)) for p in originals]
    tally = Tally()
    for i in range(n):
        raw, orig = sources[i % len(sources)]
        bad, kind = damage(raw, rng)
        path = workdir / f"case{i}.mcap"
        path.write_bytes(bad)
        label = f"recording case {i} ({kind})"

        def read(path: Path = path, label: str = label, kind: str = kind,
                 orig: Any = orig) -> str:
            try:
                back = read_run(path)
            except RecordingError as exc:
                if "\n" in str(exc):
                    tally.bad.append(f"{label}: message of several lines: {exc}")
                return f"read_run: refused ({kind})"
            wrong = same_prefix(back, orig)
            if wrong:
                tally.bad.append(f"{label}: accepted with wrong data: {wrong}")
            return f"read_run: {back.status} ({kind})"

        _guard(tally, label, read)
        argv = ["replay", str(path)] + (["--verify"] if i % verify_every == 0 else [])

        def replay(path: Path = path, label: str = label, argv: list[str] = argv) -> str:
            rc, _out, err = _cli(argv)
            if rc not in (0, 2) or (rc and not _one_line_error(err)):
                tally.bad.append(f"{label}: replay exit {rc}, stderr {err!r}")
            return f"replay{' --verify' if len(argv) > 2 else ''}: exit {rc}"

        _guard(tally, label, replay)
    return tally


def make_recordings(workdir: Path) -> list[Path]:
    """Record a 30 s adaptive run twice: 256 kB chunks (~8) and 64 kB chunks (~30)."""
    from cosim.recording import McapRecorder
    from cosim.run import run_scenario
    from cosim.scenario import load_scenario

    big, small = workdir / "chunks_256k.mcap", workdir / "chunks_64k.mcap"
    scenario = load_scenario(ROOT / "results" / "scenarios" / "triangle_adaptive.toml")
    # (the default chunk holds minutes of a run: a 30 s file would have one chunk only)
    run_scenario(scenario, out=None, recorders=[McapRecorder(big, chunk_size=1 << 18),
                                                McapRecorder(small, chunk_size=1 << 16)],
                 duration=30.0)
    return [big, small]


def _report(name: str, tally: Tally) -> None:
    print(f"{name}: {sum(tally.outcomes.values())} checks, slowest {tally.slowest:.2f} s")
    for kind, count in sorted(tally.outcomes.items()):
        print(f"  {count:5d}  {kind}")
    for line in tally.bad:
        print(f"  VIOLATION {line}")


def main(argv: list[str] | None = None) -> int:
    """Run a campaign and print the outcome counts; exit 1 on any violation."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=500)
    ap.add_argument("--recordings", type=int, default=230)
    ap.add_argument("--live", type=int, default=300, help="live server cases")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cwd = os.getcwd()
        os.chdir(work)  # a mutated scenario must not write into the tree
        try:
            t0 = time.perf_counter()
            s = scenario_campaign(args.scenarios, args.seed, work)
            t1 = time.perf_counter()
            r = recording_campaign(args.recordings, args.seed, make_recordings(work), work)
            t2 = time.perf_counter()
        finally:
            os.chdir(cwd)
    _report(f"scenarios ({args.scenarios} cases, seed {args.seed}, {t1 - t0:.1f} s)", s)
    _report(f"recordings ({args.recordings} cases, seed {args.seed}, {t2 - t1:.1f} s)", r)
    from fuzz_live import live_campaign

    t3 = time.perf_counter()
    live = live_campaign(args.live, args.seed)
    _report(f"live server ({args.live} cases, seed {args.seed}, "
            f"{time.perf_counter() - t3:.1f} s)", live)
    return 1 if s.bad or r.bad or live.bad else 0


if __name__ == "__main__":
    sys.exit(main())
