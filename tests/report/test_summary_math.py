import numpy as np

from gcs.report.summary import settle_time


def test_settle_time_is_after_the_last_violation():
    t = np.arange(10.0)
    err = np.array([1, 1, 0.05, 0.2, 0.05, 0.01, 0.01, 0.01, 0.01, 0.01])
    assert settle_time(t, err, 0.1) == 4.0
    assert settle_time(t, err, 0.04) == 5.0


def test_never_settled_is_none_and_always_settled_is_start():
    t = np.arange(5.0)
    assert settle_time(t, np.full(5, 0.5), 0.1) is None
    assert settle_time(t, np.array([0.5, 0.01, 0.01, 0.01, 0.2]), 0.1) is None
    assert settle_time(t, np.full(5, 0.01), 0.1) == 0.0
