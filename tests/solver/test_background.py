"""Background work: results in item order whatever thread did the work, errors re-raised,
cancelled work never returned as if complete."""

import threading
import time

import pytest

from optiporous.solver.rays.pool import BackgroundMap


def test_results_in_item_order_and_the_caller_helps():
    seen = []
    caller = threading.get_ident()
    caller_working = threading.Event()

    def work(i, delay):
        if threading.get_ident() == caller:
            caller_working.set()
        else:  # the helper waits until the caller helps
            caller_working.wait(10)
        time.sleep(delay)
        seen.append(threading.get_ident())
        return i * i

    items = [(i, 0.01 * (i % 3)) for i in range(12)]
    out = BackgroundMap(work, items, helpers=1).result()
    assert out == [i * i for i in range(12)]
    assert caller in seen and len(set(seen)) == 2  # the caller and the helper both worked


def test_cancel_after_all_items_started_keeps_the_results():
    pool = BackgroundMap(lambda i: i + 1, [(1,)], helpers=1)
    while pool.last_end is None:
        time.sleep(0.001)
    pool.cancel()  # nothing was dropped
    assert pool.result() == [2]


def test_no_helpers_runs_everything_in_the_caller():
    ids = []
    pool = BackgroundMap(lambda i: ids.append(threading.get_ident()) or i, [(1,), (2,)], 0)
    assert ids == []  # nothing ran before result()
    assert pool.result() == [1, 2] and set(ids) == {threading.get_ident()}


def test_an_error_in_a_helper_is_raised_by_result():
    def work(i):
        if i == 3:
            raise ValueError("item 3 is bad")
        return i

    with pytest.raises(ValueError, match="item 3 is bad"):
        BackgroundMap(work, [(i,) for i in range(6)], helpers=2).result()


def test_cancelled_work_is_not_returned_as_complete():
    pool = BackgroundMap(lambda i: time.sleep(0.02) or i, [(i,) for i in range(50)], 1)
    pool.cancel()
    with pytest.raises(RuntimeError, match="cancelled"):
        pool.result()


@pytest.mark.parametrize("helpers", [0, 1, 2])
def test_finish_runs_once_on_all_results_in_the_thread_that_ends_the_last_item(helpers):
    calls = []

    def finish(out):
        calls.append((list(out), threading.get_ident()))
        return sum(out)

    pool = BackgroundMap(lambda i: i * i, [(i,) for i in range(7)], helpers, finish=finish)
    if helpers:  # the helpers end the work (and finish it) without the caller
        while pool.final is None:
            time.sleep(0.001)
        assert calls[0][1] != threading.get_ident()
    assert pool.result() == [i * i for i in range(7)]
    assert pool.final == sum(i * i for i in range(7))
    assert len(calls) == 1 and calls[0][0] == [i * i for i in range(7)]


def test_an_error_in_finish_is_raised_by_result():
    def finish(out):
        raise ValueError("the merge failed")

    with pytest.raises(ValueError, match="the merge failed"):
        BackgroundMap(lambda i: i, [(i,) for i in range(3)], 1, finish=finish).result()
