"""The PX4 offboard start-up and landing sequence, as a pure state machine driven by the loop.

stream setpoints -> arm -> OFFBOARD (confirmed by HEARTBEAT) -> fly -> LAND -> disarmed.
Commands are re-sent every `retry_s` until the vehicle shows their effect; nothing blocks.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from enum import Enum

from gcs.mavlink.px4 import Px4Mode, mavlink2

from .vehicle_view import VehicleView

log = logging.getLogger(__name__)


class Phase(Enum):
    PRESTREAM = "prestream"
    ARMING = "arming"
    ENGAGING = "engaging"
    FLYING = "flying"
    SAFETY = "safety"  # a safety limit was breached: the vehicle was switched to HOLD or LAND
    LANDING = "landing"
    DONE = "done"
    FAILED = "failed"


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]


def _set_mode(mode: Px4Mode, armed: bool) -> Command:
    return Command(mavlink2.MAV_CMD_DO_SET_MODE, mode.set_mode_params(armed) + (0.0, 0.0, 0.0, 0.0))


ARM = Command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


@dataclass
class OffboardSequencer:
    prestream_s: float
    land_timeout_s: float
    retry_s: float = 0.5
    max_attempts: int = 10
    phase: Phase = Phase.PRESTREAM
    failure: str | None = None
    _phase_since: float | None = None
    _last_sent: float | None = None
    _attempts: int = 0
    _safety_mode: Px4Mode = Px4Mode.HOLD

    def _enter(self, phase: Phase, now: float) -> None:
        log.info("phase %s -> %s", self.phase.value, phase.value)
        self.phase, self._phase_since, self._last_sent, self._attempts = phase, now, None, 0

    def _retry(self, now: float, cmd: Command, what: str) -> list[Command]:
        if self._last_sent is not None and now - self._last_sent < self.retry_s:
            return []
        if self._attempts >= self.max_attempts:
            self.failure = f"vehicle did not {what} after {self._attempts} attempts"
            log.error(self.failure)
            self._enter(Phase.FAILED, now)
            return []
        self._last_sent = now
        self._attempts += 1
        return [cmd]

    def request_land(self, now: float) -> None:
        if self.phase not in (Phase.LANDING, Phase.DONE):
            self._enter(Phase.LANDING, now)

    def request_safety(self, now: float, mode: Px4Mode, reason: str) -> None:
        """Stop streaming and switch the vehicle to HOLD or LAND (a safety limit was breached)."""
        if self.phase in (Phase.SAFETY, Phase.LANDING, Phase.DONE):
            return
        self.failure = f"safety: {reason}"
        log.error("%s: switching the vehicle to %s", self.failure, mode.name)
        self._safety_mode = mode
        self._enter(Phase.SAFETY, now)

    def update(self, now: float, view: VehicleView) -> list[Command]:
        if self._phase_since is None:
            self._phase_since = now
        elapsed = now - self._phase_since
        if self.phase is Phase.PRESTREAM:
            if elapsed >= self.prestream_s:
                # A vehicle already flying under another controller is taken over without re-arming.
                self._enter(Phase.ENGAGING if view.armed else Phase.ARMING, now)
            return []
        if self.phase is Phase.ARMING:
            if view.armed:
                self._enter(Phase.ENGAGING, now)
                return []
            return self._retry(now, ARM, "arm")
        if self.phase is Phase.ENGAGING:
            if view.mode is Px4Mode.OFFBOARD and view.armed:
                self._enter(Phase.FLYING, now)
                return []
            if not view.armed:
                self._enter(Phase.ARMING, now)
                return []
            return self._retry(now, _set_mode(Px4Mode.OFFBOARD, view.armed), "enter OFFBOARD")
        if self.phase is Phase.FLYING:
            if view.mode is not Px4Mode.OFFBOARD:
                self.failure = f"vehicle left OFFBOARD (mode {view.mode.name if view.mode else 'unknown'})"
                log.error(self.failure)
                self._enter(Phase.FAILED, now)
            return []
        if self.phase is Phase.SAFETY:
            if view.mode is self._safety_mode or not view.armed:
                return []
            return self._retry(now, _set_mode(self._safety_mode, True), f"enter {self._safety_mode.name}")
        if self.phase is Phase.LANDING:
            if not view.armed:
                self._enter(Phase.DONE, now)
                return []
            if elapsed > self.land_timeout_s:
                self.failure = f"vehicle still armed {self.land_timeout_s:.0f} s after LAND"
                log.error(self.failure)
                self._enter(Phase.FAILED, now)
                return []
            if view.mode is Px4Mode.LAND:
                return []
            return self._retry(now, _set_mode(Px4Mode.LAND, True), "enter LAND")
        return []

    @property
    def engaged(self) -> bool:
        return self.phase is Phase.FLYING

    @property
    def streaming(self) -> bool:
        """Setpoints are streamed until LAND is requested."""
        return self.phase in (Phase.PRESTREAM, Phase.ARMING, Phase.ENGAGING, Phase.FLYING)
