"""The deal of rows to threads that the numba kernels and the stage tables' fill use: every row
exactly once, in a snake, each thread's rows one contiguous block of a static parallel loop (the
first ``n % nt`` blocks one row longer), so that rows whose work falls (or rises) steadily with
their index are shared evenly; and the fill's tables do not depend on the deal."""
import numpy as np
import pytest

from ddp.engines.numba_helpers import _deal_py, deal


@pytest.mark.parametrize("nt", [1, 2, 3, 4])
def test_deal_is_a_permutation_and_the_compiled_twin_agrees(nt):
    for n in range(0, 61):
        d = _deal_py(n, nt)
        assert sorted(d.tolist()) == list(range(n))
        np.testing.assert_array_equal(deal(n, nt), d)


@pytest.mark.parametrize("nt", [1, 2, 3, 4, 8])
def test_each_block_of_a_static_schedule_takes_one_row_of_every_round(nt):
    # a static schedule of n iterations on nt threads: blocks of n // nt, the first n % nt one longer
    for n in range(0, 61):
        d = _deal_py(n, nt).tolist()
        start = 0
        for r in range(nt):
            size = n // nt + (1 if r < n % nt else 0)
            rounds = sorted(i // nt for i in d[start:start + size])
            assert rounds == list(range(size)), (n, nt, r)
            start += size


def test_deal_of_two_threads_is_the_snake_written_out():
    # by hand: rounds (0 1) (2 3) (4 5) (6 7) (8 9), every second round reversed; a last partial
    # round goes to the first threads, whose blocks are the longer ones
    assert _deal_py(10, 2).tolist() == [0, 3, 4, 7, 8, 1, 2, 5, 6, 9]
    assert _deal_py(7, 2).tolist() == [0, 3, 4, 6, 1, 2, 5]
    assert _deal_py(7, 3).tolist() == [0, 5, 6, 1, 4, 2, 3]


@pytest.mark.parametrize("n", [50, 51])
def test_rows_of_steadily_falling_work_are_shared_evenly(n):
    # rows whose work falls by one unit a row: round-robin would give the first thread n/2 units
    # more; the snake leaves one row's step at most, plus the odd row of a partial round
    work = np.arange(n, 0, -1.0)
    d = _deal_py(n, 2)
    half = (n + 1) // 2
    first, second = work[d[:half]].sum(), work[d[half:]].sum()
    assert abs(first - second) <= 1.0 + (work.min() if n % 2 else 0.0)


def test_the_stage_tables_do_not_depend_on_the_deal(monkeypatch):
    from phev_cosim.dp import pair_kernels
    from phev_cosim.dp.variants import RECOMMENDED
    from phev_cosim.validation.validate import ValidationConfig, problem_for

    calls = []
    fill = pair_kernels._fill
    monkeypatch.setattr(pair_kernels, "_fill", lambda *a: (calls.append(a), fill(*a)))
    problem_for(ValidationConfig(cycle="udds"), RECOMMENDED, 41).stage(0)
    assert calls
    *args, nt, out_f, out_b = calls[0]         # (the caller edits its outputs afterwards)
    tables = []
    for n_deal in (nt, 1, 3, 7):
        f, b = np.zeros_like(out_f), np.zeros_like(out_b)
        fill(*args, n_deal, f, b)
        tables.append((f, b))
    for f, b in tables[1:]:
        np.testing.assert_array_equal(f, tables[0][0])
        np.testing.assert_array_equal(b, tables[0][1])
