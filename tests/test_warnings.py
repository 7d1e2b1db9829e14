"""A flood of one warning writes a few lines and counts the rest."""
import logging

from gcs.runtime import RateLimitedWarnings


def test_the_first_few_of_a_kind_pass_the_rest_are_counted():
    f = RateLimitedWarnings(first=3)
    log = logging.getLogger("test.flood")
    records = [log.makeRecord(log.name, logging.WARNING, __file__, 1, "dropped sample on %s", ("k",), None)
               for _ in range(1000)]
    passed = [f.filter(r) for r in records]
    assert sum(passed) == 3 and passed[:3] == [True] * 3
    assert "only counted" in str(records[2].msg)
    assert f.counts() == {"test.flood: dropped sample on %s": 1000}
    info = log.makeRecord(log.name, logging.INFO, __file__, 1, "fine", (), None)
    assert all(f.filter(info) for _ in range(10))
