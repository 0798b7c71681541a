"""The C heap keeps freed memory for reuse (``mocap_gpdm.heap``): seen in the page faults of a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from mocap_gpdm import heap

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
    if sys.argv[1] == "reuse":
        with reusing_freed_memory() as applied:
            work()  # the first round in the block fills the heap
            print(applied, faults())
    else:
        print(None, faults())
    """
)


def _faults(mode: str) -> tuple[str, int]:
    # as a user starts it: without heap variables (a Dask cluster's nannies set them in this process)
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    run = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True, check=True, env=env)
    out = run.stdout
    applied, faults = out.split()
    return applied, int(faults)


@glibc_only
def test_freed_arrays_are_reused_instead_of_faulting_in_again():
    applied, reused = _faults("reuse")
    _, default = _faults("default")
    pages = 8 * 1_000_000 // 4096  # the eight arrays' pages, once
    assert applied == "True"
    assert default > 10 * pages  # glibc's own thresholds: the heap is trimmed and grown again every round
    assert reused < pages // 10  # kept: no round faults them in again


@pytest.fixture
def no_heap_variables(monkeypatch):
    """This process's environment without heap variables (a Dask cluster's nannies set them here)."""
    for name in [k for k in os.environ if k.startswith("MALLOC_") or k == "GLIBC_TUNABLES"]:
        monkeypatch.delenv(name)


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
