"""The deal of rows to threads that the numba kernels and the stage tables' fill use: every row
exactly once, in a snake, so that rows whose work falls (or rises) steadily with their index are
shared evenly between the threads' contiguous blocks of a static parallel loop."""
import numpy as np
import pytest

from ddp.engines.numba_helpers import _deal_py, deal


@pytest.mark.parametrize("nt", [1, 2, 3, 4])
def test_deal_is_a_permutation_and_the_compiled_twin_agrees(nt):
    for n in range(0, 61):
        d = _deal_py(n, nt)
        assert sorted(d.tolist()) == list(range(n))
        np.testing.assert_array_equal(deal(n, nt), d)


def test_deal_of_two_threads_is_the_snake_written_out():
    # by hand: rounds (0 1) (2 3) (4 5) (6 7) (8 9), every second round reversed
    assert _deal_py(10, 2).tolist() == [0, 3, 4, 7, 8, 1, 2, 5, 6, 9]
    assert _deal_py(7, 3).tolist() == [0, 5, 6, 1, 4, 2, 3]


def test_rows_of_steadily_falling_work_are_shared_evenly():
    # 50 engine-speed rows whose work falls by one unit a row: a round-robin deal gives the first
    # thread 25 units more; the snake leaves one row's step at most
    work = np.arange(50, 0, -1.0)
    d = _deal_py(50, 2)
    first, second = work[d[:25]].sum(), work[d[25:]].sum()
    assert abs(first - second) <= 1.0
    assert work[0::2].sum() - work[1::2].sum() == 25.0
