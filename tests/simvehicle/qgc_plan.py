"""A QGroundControl .plan file as the MISSION_ITEM_INT fields QGroundControl uploads from it (mission, geofence,
rally points), for tests that fly a plan with a pymavlink client."""
from __future__ import annotations

import json
import math
from pathlib import Path

from gcs.mavlink.px4 import mavlink2

M = mavlink2


def _item(seq: int, frame: int, command: int, params, mission_type: int) -> dict:
    p = [math.nan if v is None else float(v) for v in params]
    return dict(seq=seq, frame=frame, command=command, current=int(seq == 0 and mission_type == 0), autocontinue=1,
                param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=round(p[4] * 1e7), y=round(p[5] * 1e7),
                z=p[6], mission_type=mission_type)


def plan_items(path: Path) -> dict[int, list[dict]]:
    """{MAV_MISSION_TYPE: [MISSION_ITEM_INT fields]} of a .plan (QGC `PlanMasterController` upload order)."""
    plan = json.loads(Path(path).read_text())
    mission = [_item(k, it["frame"], it["command"], it["params"], M.MAV_MISSION_TYPE_MISSION)
               for k, it in enumerate(plan["mission"]["items"])]
    fence: list[dict] = []
    for poly in plan["geoFence"]["polygons"]:
        cmd = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly["inclusion"]
               else M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        n = len(poly["polygon"])
        fence += [_item(len(fence) + k, M.MAV_FRAME_GLOBAL, cmd, [n, 0, 0, 0, lat, lon, 0], M.MAV_MISSION_TYPE_FENCE)
                  for k, (lat, lon) in enumerate(poly["polygon"])]
    for c in plan["geoFence"]["circles"]:
        cmd = M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if c["inclusion"] else M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
        lat, lon = c["circle"]["center"]
        fence.append(_item(len(fence), M.MAV_FRAME_GLOBAL, cmd, [c["circle"]["radius"], 0, 0, 0, lat, lon, 0],
                           M.MAV_MISSION_TYPE_FENCE))
    rally = [_item(k, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_RALLY_POINT, [0, 0, 0, 0, lat, lon, alt],
                   M.MAV_MISSION_TYPE_RALLY) for k, (lat, lon, alt) in enumerate(plan["rallyPoints"]["points"])]
    return {M.MAV_MISSION_TYPE_MISSION: mission, M.MAV_MISSION_TYPE_FENCE: fence, M.MAV_MISSION_TYPE_RALLY: rally}
