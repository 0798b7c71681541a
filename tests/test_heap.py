"""The C heap keeps freed memory for reuse (``mocap_gpdm.heap``): seen in the page faults of a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from mocap_gpdm import heap
from tests.conftest import heap_variables

glibc_only = pytest.mark.skipif(heap._glibc() is None, reason="the heap settings are glibc's (Linux)")

#: A fresh process allocates eight 1 MB arrays and frees them, 20 times over (inside the block, or
#: not), and prints whether the block took and the minor page faults of those 20 rounds.
_FAULTS = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    from mocap_gpdm.heap import reusing_freed_memory

    def work():
        for _ in range(20):
            arrays = [np.ones(125_000) for _ in range(8)]
            del arrays

    def faults():
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        work()
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

    work()  # glibc's adaptive thresholds settle on the first frees
    if sys.argv[1] in ("reuse", "borrow"):
        with reusing_freed_memory(borrow=sys.argv[1] == "borrow") as applied:
            work()  # the first round in the block fills the heap
            print(applied, faults())
        print(faults())  # after the block
    else:
        print(None, faults())
    """
)


def _faults(mode: str, **variables: str) -> tuple[str, int, int | None]:
    """Whether the block took, the page faults in it and (for a block) after it, in a fresh process
    whose environment sets the heap ``variables`` and no others (a user's process: this one's may
    have a Dask cluster's nannies' variables)."""
    heap_set = set(heap_variables())
    env = {k: v for k, v in os.environ.items() if k not in heap_set}
    run = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True, check=True,
                         env=env | variables)  # fmt: skip
    applied, faults, *after = run.stdout.split()
    return applied, int(faults), int(after[0]) if after else None


@glibc_only
def test_freed_arrays_are_reused_instead_of_faulting_in_again():
    applied, reused, _ = _faults("reuse")
    _, default, _ = _faults("default")
    pages = 8 * 1_000_000 // 4096  # the eight arrays' pages, once
    assert applied == "True"
    assert default > 10 * pages  # glibc's own thresholds: the heap is trimmed and grown again every round
    assert reused < pages // 10  # kept: no round faults them in again


@glibc_only
def test_blocks_nest_and_the_last_one_out_relaxes_the_heap(monkeypatch, no_heap_variables):
    calls = []
    monkeypatch.setattr(heap, "_set", lambda libc, thresholds: calls.append(thresholds) or True)
    with heap.reusing_freed_memory() as outer:
        with heap.reusing_freed_memory() as inner:
            assert outer and inner
        assert calls == [heap.REUSE_THRESHOLDS]
    assert calls == [heap.REUSE_THRESHOLDS, heap.AFTER_THRESHOLDS]


@pytest.mark.parametrize(
    "variable, value",
    [("MALLOC_TRIM_THRESHOLD_", "65536"), ("MALLOC_MMAP_THRESHOLD_", "1048576"),
     ("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=65536")],
)  # fmt: skip
def test_a_process_whose_owner_set_the_heap_is_left_alone(monkeypatch, no_heap_variables, variable, value):
    monkeypatch.setenv(variable, value)
    calls = []
    monkeypatch.setattr(heap, "_set", lambda libc, thresholds: calls.append(thresholds) or True)
    with heap.reusing_freed_memory() as applied:
        assert applied is False
    assert heap.reuse_freed_memory() is False and calls == []


@glibc_only
def test_a_borrowed_block_reuses_freed_memory_and_gives_back_the_environments_heap():
    """A Dask worker's nanny sets MALLOC_TRIM_THRESHOLD_=65536: every 1 MB array is a fresh mapping.
    A plain block leaves that alone; a borrowed one (a task of ours) reuses, then restores it."""
    pages = 8 * 1_000_000 // 4096
    nanny = {"MALLOC_TRIM_THRESHOLD_": "65536"}
    applied, plain, _ = _faults("reuse", **nanny)
    assert applied == "False" and plain > 10 * pages
    applied, borrowed, after = _faults("borrow", **nanny)
    assert applied == "True" and borrowed < pages // 10
    assert after > 10 * pages  # the nanny's setting is back: freed memory goes to the system at once


@pytest.mark.parametrize(
    "variables, restored",
    [({"MALLOC_TRIM_THRESHOLD_": "65536"}, (128 * 1024, 65536)),
     ({"MALLOC_MMAP_THRESHOLD_": "1048576", "MALLOC_TRIM_THRESHOLD_": "4194304"}, (1048576, 4194304)),
     ({"MALLOC_MMAP_THRESHOLD_": "262144"}, (262144, 128 * 1024)),
     ({"MALLOC_TRIM_THRESHOLD_": "64k"}, None),  # not a plain number: left alone
     ({"MALLOC_TRIM_THRESHOLD_": "65536", "MALLOC_TOP_PAD_": "0"}, None),
     ({"MALLOC_TRIM_THRESHOLD_": "65536", "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"}, None),
     ({}, "default")],
)  # fmt: skip
def test_a_borrowed_block_restores_the_thresholds_the_environment_set(monkeypatch, no_heap_variables, variables,
                                                                        restored):  # fmt: skip
    for name, value in variables.items():
        monkeypatch.setenv(name, value)
    calls = []
    monkeypatch.setattr(heap, "_glibc", lambda: _FakeGlibc(calls))
    monkeypatch.setattr(heap, "_set", lambda libc, thresholds: calls.append(thresholds) or True)
    with heap.reusing_freed_memory(borrow=True) as applied:
        with heap.reusing_freed_memory(borrow=True) as inner:  # nested: the outermost one restores
            assert inner is applied
    if restored is None:
        assert applied is False and calls == []
    else:
        after = heap.AFTER_THRESHOLDS if restored == "default" else restored
        assert applied is True and calls == [heap.REUSE_THRESHOLDS, after, "trim"]


class _FakeGlibc:
    """Stands for glibc where the test only checks which thresholds are set."""

    def __init__(self, calls: list) -> None:
        self.calls = calls

    def malloc_trim(self, pad) -> int:
        self.calls.append("trim")
        return 1
