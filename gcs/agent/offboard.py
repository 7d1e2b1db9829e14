"""The PX4 offboard sequence, as a pure state machine driven by the loop with `now`:

  preflight gate -> (the coordinator's order) -> stream setpoints -> arm -> OFFBOARD (confirmed by HEARTBEAT)
  -> fly -> LAND -> disarmed,
  and in flight: link outage -> (the vehicle's failsafe: HOLD) -> link back -> prestream -> OFFBOARD -> fly.

A command is re-sent every `retry_s` until the vehicle shows its effect, but not while an ACCEPTED
acknowledgement of it is younger than `effect_wait_s` (a command already acknowledged is not sent again).
A mode change (or a disarm) once engaged counts only when it persists over `MODE_CHANGE_HEARTBEATS` heartbeats: a
single (spoofed or corrupted) HEARTBEAT is no reason to give up. A command the vehicle refuses outright (DENIED,
FAILED, UNSUPPORTED) fails at once, with what the vehicle said. Nothing blocks.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from enum import Enum

from gcs.bus.messages import SwarmCommand
from gcs.mavlink.px4 import Px4Mode, mavlink2

from .vehicle_view import VehicleView

log = logging.getLogger(__name__)
MODE_CHANGE_HEARTBEATS = 2
STALE_REPORT_S = 1.0  # after engaging, a heartbeat may still tell the mode from before the switch
# Back from an outage, the stream before OFFBOARD again is this short (or `prestream_s`, if shorter): PX4 takes
# OFFBOARD as soon as its last setpoint is younger than COM_OF_LOSS_T, and the vehicle holds meanwhile
RESUME_PRESTREAM_S = 0.3
REFUSALS = {mavlink2.MAV_RESULT_DENIED: "DENIED", mavlink2.MAV_RESULT_FAILED: "FAILED",
            mavlink2.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED"}  # final answers: asking again changes nothing


class Phase(Enum):
    CHECKING = "checking"  # the preflight gate of the vehicle runs: nothing is armed or streamed
    READY = "ready"  # the gate passed: waiting for the coordinator's order to arm (or a flight to rejoin)
    REFUSED = "refused"  # the gate failed: this vehicle is not armed; waiting to be stopped
    PRESTREAM = "prestream"
    ARMING = "arming"
    ENGAGING = "engaging"
    FLYING = "flying"
    OUTAGE = "outage"  # the link went silent in flight: no setpoints; the vehicle fails over to HOLD on its own
    SAFETY = "safety"  # a safety limit was breached: the vehicle was switched to HOLD or LAND
    LANDING = "landing"
    DONE = "done"
    FAILED = "failed"


WAITING = (Phase.CHECKING, Phase.READY, Phase.REFUSED)  # before anything is armed


@dataclass(frozen=True)
class Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]


def _set_mode(mode: Px4Mode, armed: bool) -> Command:
    return Command(mavlink2.MAV_CMD_DO_SET_MODE, mode.set_mode_params(armed) + (0.0, 0.0, 0.0, 0.0))


LANDING_MODES = (Px4Mode.LAND, Px4Mode.RTL)  # modes a vehicle on the ground must leave before it is armed
ARM = Command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
REQUEST_HEARTBEAT = Command(mavlink2.MAV_CMD_REQUEST_MESSAGE,
                            (float(mavlink2.MAVLINK_MSG_ID_HEARTBEAT), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))


@dataclass(frozen=True)
class Outage:
    """One link outage in flight (local monotonic times; None: not (yet) happened)."""

    start: float
    link_back: float | None = None
    vehicle_hold: float | None = None  # when the vehicle was seen in its failsafe mode
    resumed: float | None = None  # back in OFFBOARD under formation control


@dataclass
class OffboardSequencer:
    prestream_s: float
    land_timeout_s: float
    resume: str = "auto"  # after an outage: auto (re-engage) | hold (leave the vehicle holding)
    retry_s: float = 0.5
    effect_wait_s: float = 3.0
    max_attempts: int = 10
    phase: Phase = Phase.CHECKING
    failure: str | None = None
    refused: bool = False  # the preflight gate refused the vehicle
    outages: list[Outage] = field(default_factory=list)
    _phase_since: float | None = None
    _last_sent: float | None = None
    _attempts: int = 0
    _safety_mode: Px4Mode = Px4Mode.HOLD
    _heartbeats_at_entry: int = 0  # a mode change is judged on heartbeats received in this phase only

    def _enter(self, phase: Phase, now: float, view: VehicleView | None = None) -> None:
        log.info("phase %s -> %s", self.phase.value, phase.value)
        self.phase, self._phase_since, self._last_sent, self._attempts = phase, now, None, 0
        if view is not None:
            self._heartbeats_at_entry = view.heartbeat_count

    def _fail(self, now: float, why: str, view: VehicleView | None = None, since: float | None = None) -> None:
        said = view.recent_warning(now, since) if view is not None else ""
        self.failure = why + (f" (it said: {said})" if said else "")
        log.error(self.failure)
        self._enter(Phase.FAILED, now)

    def gate_done(self, now: float, passed: bool, why: str = "") -> None:
        """The preflight gate's verdict: wait for the order to arm, or stay on the ground refused."""
        if self.phase is not Phase.CHECKING:
            return
        if passed:
            self._enter(Phase.READY, now)
            return
        self.refused, self.failure = True, f"preflight refused: {why}"
        log.error("%s; not arming", self.failure)
        self._enter(Phase.REFUSED, now)

    def go(self, now: float) -> None:
        """The coordinator ordered the arm (or the flight is already on): start the offboard sequence."""
        if self.phase is Phase.READY:
            self._enter(Phase.PRESTREAM, now)

    def _retry(self, now: float, cmd: Command, what: str, view: VehicleView) -> list[Command]:
        if self._last_sent is not None:
            ack = view.acks.get(cmd.command)
            fresh = ack is not None and ack[1] >= self._last_sent
            if fresh and ack[0] in REFUSALS:
                self._fail(now, f"vehicle refused to {what} (COMMAND_ACK {REFUSALS[ack[0]]})", view)
                return []
            acked = fresh and ack[0] == mavlink2.MAV_RESULT_ACCEPTED
            if now - self._last_sent < (self.effect_wait_s if acked else self.retry_s):
                return []
        if self._attempts >= self.max_attempts:
            self._fail(now, f"vehicle did not {what} after {self._attempts} attempts", view)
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

    @property
    def resuming(self) -> bool:
        """Between an outage and being back in OFFBOARD."""
        return bool(self.outages) and self.outages[-1].resumed is None

    def link_lost(self, now: float, reason: str) -> None:
        """The link went silent in flight: stop streaming (never fly blind) and record an outage."""
        if self.phase is Phase.FLYING:
            self.outages.append(Outage(now))
        elif not (self.resuming and self.phase in (Phase.PRESTREAM, Phase.ARMING, Phase.ENGAGING)):
            return
        log.warning("link outage: %s; no setpoints until it is back", reason)
        self._enter(Phase.OUTAGE, now)
        self._heartbeats_at_entry = -1  # unknown: taken at the first update

    def _resumed(self, now: float) -> None:
        self._note(resumed=now)
        log.info("re-engaged %.1f s after the outage began", now - self.outages[-1].start)

    def _note(self, **kw: float) -> None:
        last = self.outages[-1]
        self.outages[-1] = Outage(**{**vars(last), **{k: v for k, v in kw.items() if getattr(last, k) is None}})

    def update(self, now: float, view: VehicleView, link_ok: bool = True) -> list[Command]:
        if self._phase_since is None:
            self._phase_since = now
        elapsed = now - self._phase_since
        if self.phase in WAITING:
            return []
        if self.phase is Phase.PRESTREAM:
            if elapsed >= (min(self.prestream_s, RESUME_PRESTREAM_S) if self.resuming else self.prestream_s):
                # A vehicle already flying under another controller is taken over without re-arming.
                self._enter(Phase.ENGAGING if view.armed else Phase.ARMING, now)
            return []
        if self.phase is Phase.ARMING:
            if view.armed:
                self._enter(Phase.ENGAGING, now)
                return []
            if view.mode in LANDING_MODES:
                # a vehicle left in LAND (or RTL) by its last flight disarms the moment it is armed (PX4's land
                # detector): HOLD first, as a pilot would
                return self._retry(now, _set_mode(Px4Mode.HOLD, False), "leave " + view.mode.name, view)
            if self._acknowledged(view, ARM.command) and now - self._last_sent >= self.effect_wait_s:
                # it accepted, and is not armed: it disarmed at once (PX4's COM_DISARM_PRFLT, a pre-arm check);
                # arming again would only repeat it while the rest of the swarm waits armed on the ground
                self._fail(now, f"the vehicle accepted ARM and is not armed {self.effect_wait_s:g} s later: it disarmed "
                                "on the ground", view, since=self._last_sent)
                return []
            return self._retry(now, ARM, "arm", view)
        if self.phase is Phase.ENGAGING:
            if (view.mode is Px4Mode.OFFBOARD or self._acknowledged(view, mavlink2.MAV_CMD_DO_SET_MODE)) and view.armed:
                if self.resuming:
                    self._resumed(now)
                self._enter(Phase.FLYING, now, view)  # OFFBOARD acknowledged (as MAVSDK's offboard.start)
                return []
            if not view.armed and view.armed_streak >= MODE_CHANGE_HEARTBEATS:
                # armed, then disarmed before OFFBOARD (PX4's COM_DISARM_PRFLT, a failed pre-arm check): re-arming
                # would only repeat it while the rest of the swarm waits armed on the ground
                self._fail(now, "the vehicle disarmed before it entered OFFBOARD", view)
                return []
            if not view.armed:
                return []
            return self._retry(now, _set_mode(Px4Mode.OFFBOARD, view.armed), "enter OFFBOARD", view)
        if self.phase is Phase.FLYING:
            return self._flying(now, view)
        if self.phase is Phase.OUTAGE:
            return self._outage(now, view, link_ok)
        if self.phase is Phase.SAFETY:
            if view.mode is self._safety_mode or not view.armed:
                return []
            return self._retry(now, _set_mode(self._safety_mode, True), f"enter {self._safety_mode.name}", view)
        if self.phase is Phase.LANDING:
            if not view.armed:
                self._enter(Phase.DONE, now)
                return []
            if elapsed > self.land_timeout_s:
                self._fail(now, f"vehicle still armed {self.land_timeout_s:.0f} s after LAND")
                return []
            if view.mode is Px4Mode.LAND:
                return []
            return self._retry(now, _set_mode(Px4Mode.LAND, True), "enter LAND", view)
        return []

    def _acknowledged(self, view: VehicleView, command: int) -> bool:
        ack = view.acks.get(command)
        return (self._last_sent is not None and ack is not None and ack[0] == mavlink2.MAV_RESULT_ACCEPTED
                and ack[1] >= self._last_sent)

    def _flying(self, now: float, view: VehicleView) -> list[Command]:
        fresh = view.heartbeat_count - self._heartbeats_at_entry
        if not view.armed and min(fresh, view.armed_streak) >= MODE_CHANGE_HEARTBEATS:
            self._fail(now, "the vehicle disarmed", view)  # e.g. PX4's COM_DISARM_PRFLT on the ground
            return []
        if view.mode is Px4Mode.OFFBOARD or fresh < 1:
            return []
        # PX4's offboard-loss failsafe is unmistakable (HOLD, and the system CRITICAL): one heartbeat of it is enough
        # to start re-engaging (a frozen agent notices at once); any other mode must persist
        failsafe = view.mode is Px4Mode.HOLD and view.system_status == mavlink2.MAV_STATE_CRITICAL
        settled = self._phase_since is not None and now - self._phase_since >= STALE_REPORT_S
        if min(fresh, view.mode_streak) < (1 if failsafe and settled else MODE_CHANGE_HEARTBEATS):
            return []
        if failsafe:
            # PX4's offboard-loss failsafe (COM_OBL_RC_ACT Hold): our setpoints stopped reaching it
            self.outages.append(Outage(now, link_back=now, vehicle_hold=now))
            log.warning("the vehicle failed over to HOLD (offboard loss): our setpoints did not reach it")
            self._enter(Phase.OUTAGE, now, view)
            self._heartbeats_at_entry -= 1  # the heartbeat just seen is after the outage: its mode is current
            return []
        self._fail(now, f"vehicle left OFFBOARD (mode {view.mode.name if view.mode else 'unknown'})")
        return []

    def _outage(self, now: float, view: VehicleView, link_ok: bool) -> list[Command]:
        if self._heartbeats_at_entry < 0:
            self._heartbeats_at_entry = view.heartbeat_count
        if not link_ok:
            return []
        self._note(link_back=now)
        if view.heartbeat_count == self._heartbeats_at_entry:
            # its last word on the mode predates the outage: ask for a HEARTBEAT now (PX4 answers
            # REQUEST_MESSAGE for any message) rather than wait up to a second for the next
            return self._retry(now, REQUEST_HEARTBEAT, "send a HEARTBEAT after the outage", view)
        if view.mode is Px4Mode.HOLD:
            self._note(vehicle_hold=now)
        if not view.armed:
            self._fail(now, "the vehicle disarmed during the link outage")
            return []
        if view.mode is Px4Mode.OFFBOARD:  # shorter than the vehicle's timeout: it never failed over
            self._resumed(now)
            self._enter(Phase.FLYING, now, view)
            return []
        if self.resume == "auto" and view.mode is Px4Mode.HOLD:
            log.info("link back: prestream, then OFFBOARD again")
            self._enter(Phase.PRESTREAM, now, view)
        return []

    @property
    def engaged(self) -> bool:
        return self.phase is Phase.FLYING

    @property
    def streaming(self) -> bool:
        """Setpoints are streamed until LAND is requested, and never during an outage."""
        return self.phase in (Phase.PRESTREAM, Phase.ARMING, Phase.ENGAGING, Phase.FLYING)


def apply_swarm_command(seq: OffboardSequencer, cmd: SwarmCommand | None, now: float) -> None:
    """A swarm command from the ground: land, or hold (stop streaming; the vehicle holds where it is)."""
    if cmd is None:
        return
    if cmd.command == SwarmCommand.LAND and seq.phase not in (Phase.LANDING, Phase.DONE):
        log.info("the ground says: land")  # re-sent while it stands: only the first one is news
        seq.request_land(now)
    elif cmd.command == SwarmCommand.HOLD and seq.phase not in (Phase.SAFETY, Phase.LANDING, Phase.DONE):
        log.warning("the ground says: hold")
        seq.request_safety(now, Px4Mode.HOLD, "hold commanded")
