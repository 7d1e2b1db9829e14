"""The geofence as PX4's navigator checks it (`src/modules/navigator/geofence.cpp`), pure: the uploaded polygons and
circles (inside at least one inclusion zone, if there are any, and inside no exclusion zone), GF_MAX_HOR_DIST
from home and GF_MAX_VER_DIST above it (0: off). `FenceWatch` turns a breach into GF_ACTION once per breach."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.mavlink.px4 import Px4Mode, mavlink2

from .mission import MissionItem
from .mission_flight import Geo

M = mavlink2
# GF_ACTION: 0 none, 1 warning, 2 Hold, 3 Return, 5 Land (4, flight termination, is refused by the parameter)
FENCE_ACTIONS: dict[int, Px4Mode | None] = {0: None, 1: None, 2: Px4Mode.HOLD, 3: Px4Mode.RTL, 5: Px4Mode.LAND}


@dataclass(frozen=True)
class Zone:
    inclusion: bool
    polygon_xy: np.ndarray | None = None  # (K, 2) world ENU
    center_xy: np.ndarray | None = None
    radius_m: float = 0.0

    def contains(self, xy: np.ndarray) -> bool:
        if self.polygon_xy is None:
            return math.hypot(xy[0] - self.center_xy[0], xy[1] - self.center_xy[1]) <= self.radius_m
        return point_in_polygon(xy, self.polygon_xy)


def point_in_polygon(xy: np.ndarray, poly: np.ndarray) -> bool:
    """Even-odd rule (a ray toward +x crossing the edges)."""
    x, y, inside = float(xy[0]), float(xy[1]), False
    n = len(poly)
    for i in range(n):
        (x1, y1), (x2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def zones_of(items: tuple[MissionItem, ...], geo: Geo) -> list[Zone]:
    """The fence list's polygons (param1 vertices in a row) and circles (param1 radius), in world ENU."""
    zones, k = [], 0
    while k < len(items):
        it = items[k]
        if it.command in (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            count = int(it.params[0])
            vertices = [geo.point(v, np.zeros(3))[:2] for v in items[k:k + count]]
            zones.append(Zone(inclusion=it.command == M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              polygon_xy=np.array(vertices)))
            k += max(count, 1)
            continue
        if it.command in (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            zones.append(Zone(inclusion=it.command == M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                              center_xy=geo.point(it, np.zeros(3))[:2], radius_m=float(it.params[0])))
        k += 1
    return zones


@dataclass(frozen=True, kw_only=True)
class Geofence:
    zones: tuple[Zone, ...]
    home_m: np.ndarray
    max_horizontal_m: float  # GF_MAX_HOR_DIST, 0: off
    max_vertical_m: float  # GF_MAX_VER_DIST, 0: off

    @property
    def active(self) -> bool:
        return bool(self.zones) or self.max_horizontal_m > 0 or self.max_vertical_m > 0

    def breach(self, p: np.ndarray) -> str | None:
        """Why p (world ENU) is outside the fence, or None."""
        d = p - self.home_m
        if self.max_horizontal_m > 0 and math.hypot(d[0], d[1]) > self.max_horizontal_m:
            return f"more than {self.max_horizontal_m:g} m from home"
        if self.max_vertical_m > 0 and d[2] > self.max_vertical_m:
            return f"more than {self.max_vertical_m:g} m above home"
        inclusions = [z for z in self.zones if z.inclusion]
        if inclusions and not any(z.contains(p[:2]) for z in inclusions):
            return "outside the inclusion zones"
        if any(z.contains(p[:2]) for z in self.zones if not z.inclusion):
            return "inside an exclusion zone"
        return None


@dataclass
class FenceWatch:
    """The fence of the current list and parameters (rebuilt when either changes), and whether the vehicle is
    outside it now: a breach acts once, until the vehicle is back inside."""

    breached: bool = False
    _key: tuple | None = None
    _fence: Geofence | None = field(default=None, repr=False)

    def check(self, p: np.ndarray, *, items: tuple[MissionItem, ...], version: int, geo: Geo, home_m: np.ndarray,
              max_horizontal_m: float, max_vertical_m: float) -> str | None:
        """The reason of a new breach (act on it), or None (inside, or still outside)."""
        key = (version, max_horizontal_m, max_vertical_m)
        if key != self._key:
            self._key = key
            self._fence = Geofence(zones=tuple(zones_of(items, geo)), home_m=np.asarray(home_m, float),
                                   max_horizontal_m=max_horizontal_m, max_vertical_m=max_vertical_m)
        why = self._fence.breach(p) if self._fence.active else None
        if why is None:
            self.breached = False
            return None
        if self.breached:
            return None
        self.breached = True
        return why
