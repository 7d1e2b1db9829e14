"""A Foxglove WebSocket client (the `foxglove.sdk.v1` subprotocol, over aiohttp) for the tests: it subscribes to
some topics and collects what arrives."""
from __future__ import annotations

import asyncio
import json
import struct

import aiohttp

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode: subscription id (uint32), log time (uint64 ns), payload


async def _collect(url: str, topics: list[str], count: int) -> tuple[dict[str, dict], dict[str, list[bytes]]]:
    advertised: dict[str, dict] = {}
    got: dict[str, list[bytes]] = {t: [] for t in topics}
    by_sub: dict[int, str] = {}
    async with aiohttp.ClientSession() as session:
        async with session.ws_connect(url, protocols=(SUBPROTOCOL,)) as ws:
            async for msg in ws:
                if msg.type == aiohttp.WSMsgType.TEXT:
                    d = json.loads(msg.data)
                    if d.get("op") == "advertise":
                        advertised |= {c["topic"]: c for c in d["channels"]}
                        new = [t for t in topics if t in advertised and t not in by_sub.values()]
                        subs = [{"id": len(by_sub) + k + 1, "channelId": advertised[t]["id"]} for k, t in enumerate(new)]
                        by_sub |= {s["id"]: t for s, t in zip(subs, new)}
                        if subs:
                            await ws.send_str(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg.type == aiohttp.WSMsgType.BINARY and msg.data[0] == MESSAGE_DATA:
                    sub_id, _ = struct.unpack("<IQ", msg.data[1:13])
                    got[by_sub[sub_id]].append(msg.data[13:])
                    if all(len(v) >= count for v in got.values()):
                        break
    return advertised, got


def collect(url: str, topics: list[str], count: int, timeout_s: float) -> tuple[dict[str, dict], dict[str, list[bytes]]]:
    """The channels advertised, and at least `count` messages of each of `topics` (raises on timeout)."""
    return asyncio.run(asyncio.wait_for(_collect(url, topics, count), timeout_s))
