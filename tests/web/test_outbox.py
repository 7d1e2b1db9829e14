"""A page's outbox: a slow page skips frames, never piles them up."""
import asyncio

from gcs.web.server import CONTROL_BACKLOG, Outbox


def test_a_newer_frame_replaces_the_one_waiting_and_control_messages_go_first():
    async def scenario():
        box = Outbox()
        for k in range(100):
            box.put_frame(f"frame {k}")
        box.put("topology")
        assert await box.next() == "topology"
        assert await box.next() == "frame 99"
        assert box.dropped_frames == 99
        for k in range(3 * CONTROL_BACKLOG):
            box.put(f"control {k}")
        got = [await box.next() for _ in range(CONTROL_BACKLOG)]
        assert got[0] == f"control {2 * CONTROL_BACKLOG}"  # bounded: the oldest gave way
        waiter = asyncio.create_task(box.next())
        await asyncio.sleep(0)
        assert not waiter.done()
        box.put_frame("frame 100")
        assert await asyncio.wait_for(waiter, 1) == "frame 100"
    asyncio.run(scenario())
