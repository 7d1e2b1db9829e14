"""settle_heap: before a real-time loop, the startup heap leaves the garbage collector's reach."""
from __future__ import annotations

import gc

from gcs.runtime import settle_heap


def test_settle_heap_freezes_what_is_alive_so_no_generation_holds_it() -> None:
    keep = [[i] for i in range(1000)]  # a startup heap: tracked objects that live on
    try:
        settle_heap()
        assert gc.get_freeze_count() >= len(keep)
        oldest = {id(x) for x in gc.get_objects(generation=2)}
        assert id(keep) not in oldest and not any(id(x) in oldest for x in keep)  # a full collection skips them
        made_later = [0]
        assert any(x is made_later for x in gc.get_objects(generation=0))  # what the flight allocates is collected
    finally:
        gc.unfreeze()
