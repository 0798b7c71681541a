"""Seeded fuzzing of the readers on the real files: only MocapFormatError escapes, nothing hangs.

Each case mutates one real file (BVH, AMC or its ASF, C3D, or an MCAP written from a
real clip) with its own seed — the mutations of :mod:`tests.io.fuzzing`, which
``scripts/fuzz_readers.py`` runs by the ten thousand — and loads it. A reader must
either return a clip whose joint positions are finite (NaN only where values are
missing) or raise MocapFormatError naming the file; any other exception, or a read
slower than ``TIME_LIMIT`` seconds, fails the case. About 180 cases run in a few seconds.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from .fuzzing import (
    BINARY_KINDS,
    FORMATS,
    TEXT_KINDS,
    Case,
    Source,
    cases,
    kinds_of,
    make_mcap_sources,
    mutate_binary,
    mutate_text,
    real_sources,
    run_case,
)

#: Seconds one case may take (reads take milliseconds; this only catches hangs).
TIME_LIMIT = 10.0
#: Seed of the suite's cases (the script's campaign uses its own --seed).
SEED = 20261212
#: Cases per format, and the real clips the MCAP cases are written from.
COUNTS = {"bvh": 52, "amc": 40, "c3d": 42, "mcap": 42}
MCAP_FROM = ("bvh/bandai1_walk_normal_002.bvh", "asfamc/07_01.amc+07.asf", "c3d/ezc3d_Optotrak.c3d")
#: How many sources each format has (the real data set; checked by test_sources_are_the_real_files).
N_SOURCES = {"bvh": 13, "amc": 5, "c3d": 6, "mcap": len(MCAP_FROM)}

CASES = [c for fmt in FORMATS for c in cases(fmt, N_SOURCES[fmt], COUNTS[fmt], SEED)]


class _Hung(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Interrupt the block after ``seconds`` (SIGALRM where available; else measure afterwards)."""
    usable = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    if usable:

        def handler(signum, frame):
            raise _Hung(f"no answer within {seconds} s")

        old = signal.signal(signal.SIGALRM, handler)
        signal.setitimer(signal.ITIMER_REAL, seconds)
    start = time.perf_counter()
    try:
        yield
    finally:
        if usable:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    if time.perf_counter() - start > seconds:
        raise _Hung(f"took {time.perf_counter() - start:.1f} s (limit {seconds} s)")


@pytest.fixture(scope="module")
def sources(mocap_data, tmp_path_factory) -> dict[str, list[Source]]:
    out = real_sources(mocap_data)
    out["mcap"] = make_mcap_sources(mocap_data, tmp_path_factory.mktemp("mcap"), MCAP_FROM)
    return out


def test_sources_are_the_real_files(sources):
    assert {fmt: len(items) for fmt, items in sources.items()} == N_SOURCES
    assert any("xia" in s.name for s in sources["bvh"])
    assert {s.name.split(" ")[-1] for s in sources["mcap"]} == {"(bvh)", "(amc)", "(c3d)"}


@pytest.mark.parametrize("case", CASES, ids=[f"{c.format}{c.index}-{c.kind}-{k}" for k, c in enumerate(CASES)])
def test_mutated_file_loads_or_raises_mocap_format_error(tmp_path: Path, sources, case: Case):
    source = sources[case.format][case.index]
    result = run_case(source, case, tmp_path, lambda: time_limit(TIME_LIMIT))
    assert result.outcome in ("loaded", "MocapFormatError"), f"{source.name} {case}: {result.error}"
    assert not result.non_finite, f"{source.name} {case}: loaded with non-finite joint positions"


def test_every_format_and_kind_is_covered():
    for fmt in FORMATS:
        assert {c.kind for c in CASES if c.format == fmt} == set(kinds_of(fmt)), fmt
        assert {c.index for c in CASES if c.format == fmt} == set(range(N_SOURCES[fmt])), fmt


def test_mutations_are_seeded_and_effective():
    text = b"HIERARCHY\nROOT a\n{\n  OFFSET 0 0 0\n}\nMOTION\nFrames: 2\nFrame Time: 0.01\n"
    for kind in TEXT_KINDS:
        a = mutate_text("a.bvh", text, kind, np.random.default_rng(1))
        assert a == mutate_text("a.bvh", text, kind, np.random.default_rng(1)), kind
    assert mutate_text("a.bvh", text, "dup_line", np.random.default_rng(0)) != text
    assert len(mutate_text("a.bvh", text, "drop_token", np.random.default_rng(0))) < len(text)
    assert mutate_text("a.bvh", text, "number", np.random.default_rng(0)) != text
    assert mutate_text("a.bvh", text, "header", np.random.default_rng(0)) != text
    binary = bytes(range(256)) * 8
    for kind in BINARY_KINDS:
        a = mutate_binary("a.c3d", binary, kind, np.random.default_rng(2))
        assert a == mutate_binary("a.c3d", binary, kind, np.random.default_rng(2)), kind
        assert a != binary, kind
    one_bit = mutate_binary("a.c3d", binary, "flip_bit", np.random.default_rng(3))
    assert sum(bin(x ^ y).count("1") for x, y in zip(binary, one_bit, strict=True)) == 1
