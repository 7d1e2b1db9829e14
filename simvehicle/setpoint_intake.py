"""Offboard setpoints into a vehicle's link, as PX4's `MavlinkReceiver` takes them: addressed to this vehicle (or
broadcast), MAV_FWDEXTSP on, valid (`setpoints`), then handed to the state machine; one message at a time
(`SetpointIntake`), or a host's plain SET_ATTITUDE_TARGET frames of one wake for all its vehicles at once
(`AttitudeTargetBatch`, issue 31.1).

The batch takes a vehicle's input of a wake only when every datagram on every one of its links is one whole,
unsigned SET_ATTITUDE_TARGET frame with a valid CRC (an agent's steady stream): anything else, on any of its links,
is read message by message in the order it arrived, so a command and a setpoint of one wake keep their order. The
frames' sources are counted as the per-message path counts them (the uplink's sequence, the reply address); their
payloads are unpacked in one structured array (`gcs.mavlink.fixed_frames`) and checked on (N, 4) arrays (the
quaternion's norm, the thrust's range, the type mask), and each vehicle's link takes its rows in the order they
arrived: the same setpoints, to the bit, as `parse_attitude_target` gives; a row that fails a check, or asks for
body rates, goes through the per-message functions (`parse_attitude_target`, `parse_body_rates`: the same
rejection, the same reason). Sans-IO apart from the links' own counters and sends.
"""
from __future__ import annotations

from collections import Counter
from typing import Callable, NamedTuple, Protocol, Sequence

import numpy as np

from gcs.control.frames import quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.mavlink.codec import MavCodec, SequenceLoss
from gcs.mavlink.endpoint import Transport
from gcs.mavlink.fixed_frames import FixedFrames, plain_frame_id
from gcs.mavlink.px4 import THRUST_BODY_SET, VehicleEndpoints, mavlink2

from .mission_flight import Geo
from .setpoints import (
    QUAT_NORM_TOL,
    AttitudeSetpoint,
    SetpointRejected,
    parse_attitude_target,
    parse_body_rates,
    parse_global_int,
    parse_local_ned,
)
from .state import FlightState

M = mavlink2
# SET_ATTITUDE_TARGET is a body-rate setpoint when the attitude is ignored and the roll and pitch rates are not
BODY_RATES_INSTEAD = (M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                      | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)
# the type-mask bits `parse_attitude_target` refuses (the batch leaves their rows to it)
REFUSED_BITS = (M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
                | THRUST_BODY_SET)
SET_ATTITUDE_TARGET = M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET
SEQ, SYSTEM, COMPONENT = 4, 5, 6  # where a MAVLink 2 header holds the sender's sequence number and ids
_PLAIN = {SET_ATTITUDE_TARGET: M.MAVLink_set_attitude_target_message.crc_extra}


def addressed_to(ep: VehicleEndpoints, target_system: int, target_component: int, allow_broadcast: bool) -> bool:
    """Whether a message for (target_system, target_component) is this vehicle's (system 0: broadcast, if allowed;
    component 0: any)."""
    sys_ok = target_system == ep.system_id or (allow_broadcast and target_system == 0)
    return sys_ok and target_component in (ep.component_id, 0)


class AttitudeTarget(NamedTuple):
    """The fields of one SET_ATTITUDE_TARGET that the vehicle reads (NED/FRD, as on the wire)."""

    target_system: int
    target_component: int
    type_mask: int
    q: Sequence[float]  # w, x, y, z
    rates_frd: tuple[float, float, float]
    thrust: float

    @classmethod
    def of(cls, msg: "mavlink2.MAVLink_message") -> "AttitudeTarget":
        return cls(msg.target_system, msg.target_component, msg.type_mask, msg.q,
                   (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate), msg.thrust)


class SetpointContext(Protocol):
    """What setpoints need of the vehicle (`server.VehicleContext`)."""

    fsm: FlightState
    geo: Geo
    local_origin_m: np.ndarray

    def attitude(self) -> np.ndarray: ...


class SetpointIntake:
    """One link's offboard setpoints: the SET_ATTITUDE_TARGET and SET_POSITION_TARGET_* handlers of its server."""

    def __init__(self, *, endpoints: VehicleEndpoints, vehicle: SetpointContext, ignored: Counter,
                 reject: Callable[[str, str], None]) -> None:
        self.ep, self.vehicle, self.fsm = endpoints, vehicle, vehicle.fsm
        self._ignored, self._reject = ignored, reject

    def _takes(self, kind: str, target_system: int, target_component: int) -> bool:
        if not addressed_to(self.ep, target_system, target_component, allow_broadcast=True):
            self._ignored[f"{kind}(other)"] += 1
            return False
        if not self.fsm.behaviour.accept_setpoints:  # MAV_FWDEXTSP = 0
            self._ignored[f"{kind}(MAV_FWDEXTSP=0)"] += 1
            return False
        return True

    def on_attitude_target(self, now: float, msg: "mavlink2.MAVLink_message") -> None:
        self.take_attitude_target(now, AttitudeTarget.of(msg))

    def take_attitude_target(self, now: float, target: AttitudeTarget, checked: AttitudeSetpoint | None = None) -> None:
        """One SET_ATTITUDE_TARGET; `checked`: its attitude setpoint, already checked and converted (the batch)."""
        if not self._takes("SET_ATTITUDE_TARGET", target.target_system, target.target_component):
            return
        try:
            if target.type_mask & BODY_RATES_INSTEAD == M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
                sp = parse_body_rates(target.type_mask, target.rates_frd, target.thrust, now)
            else:
                sp = checked if checked is not None else parse_attitude_target(target.type_mask, target.q, target.thrust,
                                                                             now)
        except SetpointRejected as exc:
            self._reject("bad_setpoint", f"SET_ATTITUDE_TARGET: {exc}")
        else:
            self.fsm.on_setpoint(sp)

    def on_position_target(self, now: float, msg: "mavlink2.MAVLink_message") -> None:
        if not self._takes(msg.get_type(), msg.target_system, msg.target_component):
            return
        try:
            if msg.get_msgId() == M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
                sp = parse_local_ned(msg, self.vehicle.attitude(), self.vehicle.local_origin_m, now)
            else:
                sp = parse_global_int(msg, self.vehicle.geo, now)
        except SetpointRejected as exc:
            self._reject("bad_setpoint", str(exc))
        else:
            self.fsm.on_setpoint(sp)


class BatchedLink(Protocol):
    """What the batch needs of a vehicle's link (`MavlinkServer`)."""

    codec: MavCodec
    transport: Transport
    uplink: SequenceLoss
    setpoints: SetpointIntake


Reads = Sequence[tuple[BatchedLink, Sequence[tuple[bytes, object]]]]  # a vehicle's links and their datagrams


class AttitudeTargetBatch:
    """A host's SET_ATTITUDE_TARGET frames of one wake: `takes` a vehicle's input if it is only those, `apply`
    checks them all and hands each link its own."""

    def __init__(self) -> None:
        self._frames = FixedFrames(M.MAVLink_set_attitude_target_message)
        self._kept: list[tuple[BatchedLink, bytes, float]] = []

    def takes(self, now: float, reads: Reads) -> bool:
        """Keep this vehicle's datagrams of the wake (its links' reads) if every one is a plain SET_ATTITUDE_TARGET
        frame on an unsigned datagram link, counting their sources as the per-message path does; else keep none."""
        if not any(datagrams for _, datagrams in reads):
            return False
        for server, datagrams in reads:
            if server.codec.signing is not None or not server.transport.datagram:
                return False
            if any(plain_frame_id(data, _PLAIN) is None for data, _ in datagrams):
                return False
        for server, datagrams in reads:
            for data, source in datagrams:
                server.uplink.see(data[SYSTEM], data[COMPONENT], data[SEQ])
                server.transport.reply_to(source)  # PX4 answers whoever sent the last valid frame
                self._kept.append((server, data, now))
        return True

    def apply(self) -> None:
        """Every kept frame, checked together, taken by its link in the order it arrived. The norm and the checks are
        computed on arrays (IEEE operations in `quat_normalised`'s order: the same bits); an accepted row's Euler
        angles by `parse_attitude_target`'s own conversion of its unit quaternion (numpy's vectorised arcsin and
        arctan2 may differ from `math`'s in the last bit on some CPUs)."""
        kept, self._kept = self._kept, []
        if not kept:
            return
        rows = self._frames.rows([data for _, data, _ in kept])
        q, thrust = rows["q"].astype(float), rows["thrust"].astype(float)
        masks = rows["type_mask"].astype(int)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # a refused row is computed, then dropped
            norm = np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2] + q[:, 3] * q[:, 3])
            ok = ((np.abs(norm - 1.0) <= QUAT_NORM_TOL) & (thrust >= 0.0) & (thrust <= 1.0)  # False for NaN
                  & (masks & REFUSED_BITS == 0))
            q_unit = q / norm[:, None]
        fields = zip(rows["target_system"].tolist(), rows["target_component"].tolist(), masks.tolist(),
                     rows["q"].tolist(), rows["body_roll_rate"].tolist(), rows["body_pitch_rate"].tolist(),
                     rows["body_yaw_rate"].tolist(), rows["thrust"].tolist(), ok.tolist())
        for k, ((server, _, now), (ts, tc, mask, qk, roll, pitch, yaw, th, good)) in enumerate(zip(kept, fields)):
            checked = None
            if good:
                qn = q_unit[k].copy()
                checked = AttitudeSetpoint(q_ned_frd=qn, thrust=th, type_mask=mask, time_s=now,
                                           eta_enu_rad=quat_to_euler(quat_ned_frd_to_enu_flu(qn)))
            server.setpoints.take_attitude_target(now, AttitudeTarget(ts, tc, mask, qk, (roll, pitch, yaw), th), checked)
