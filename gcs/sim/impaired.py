"""`gcs sim` on emulated links: what each controller sees when its MAVLink link or its Zenoh edges are
impaired (delayed telemetry and estimates, a delayed leader, setpoints that arrive late or never), and
the same compensation the agent process runs (`gcs.agent.compensator`), per agent. Agents on clean links
take the engine's vectorised path untouched."""
from __future__ import annotations

import math
import numpy as np

from gcs.agent.compensator import Compensator
from gcs.agent.neighbours import ExtrapolationLimits
from gcs.control.graph import Graph
from gcs.control.predictor import extrapolated, sample_age
from gcs.control.trajectory import Trajectory
from gcs.scenario.impairments import LEADER
from gcs.scenario.model import Scenario

from .wire import SimLinks

EPS = 1e-9


class _Impaired:
    def __init__(self, scenario: Scenario, wire: SimLinks, dt_ctrl: float) -> None:
        self.sc, self.wire, self.dt = scenario, wire, dt_ctrl
        self.ids = scenario.ids
        links = scenario.links
        n = scenario.n
        self.mav = [i for i, a in enumerate(self.ids) if links.mavlink(a).active]
        self.up_mask = np.array([links.mavlink(a).up.active for a in self.ids], dtype=bool)
        self.zenoh = links.zenoh_active
        self.any = bool(self.mav) or self.zenoh
        self.comps: dict[int, Compensator] = {}
        for i, a in enumerate(scenario.agents):
            spec = scenario.control.delay_compensation
            if spec.enabled and (i in self.mav or self.zenoh):
                self.comps[i] = Compensator.for_vehicle(spec, a.vehicle, dt_ctrl)
        self.p_view, self.v_view = np.zeros((n, 3)), np.zeros((n, 3))
        self.leader_dt = 1.0 / scenario.leader.rate_hz
        self.next_leader = 0.0
        self.timeout = scenario.control.neighbour_timeout_s
        self._edge_active: dict[tuple[int, int], bool] = {}
        for i in self.mav:  # the vehicle boots at rest on its spawn: the first sample is known at once
            spawn = np.asarray(scenario.agents[i].spawn_m, dtype=float)
            wire.down[self.ids[i]].latest = (-1.0, (-1.0, spawn.copy(), np.zeros(3)))

    def _active(self, receiver: int, sender: int) -> bool:
        key = (receiver, sender)
        if key not in self._edge_active:
            self._edge_active[key] = self.sc.links.zenoh(receiver, sender).active
        return self._edge_active[key]

    def observe(self, t: float, *, p_seen: np.ndarray, v_seen: np.ndarray, p_in: np.ndarray, v_in: np.ndarray,
                t_state: np.ndarray, lead: np.ndarray, nb_p: np.ndarray, nb_v: np.ndarray, nb_a: np.ndarray,
                nbr_idx: np.ndarray, nbr_w: np.ndarray, b: np.ndarray, lp0: np.ndarray, lv0: np.ndarray,
                lu0: np.ndarray, graph: Graph, traj: Trajectory) -> np.ndarray:
        """Overwrite the inputs of the impaired agents with what reaches them; returns the weights in force."""
        if not self.any:
            return nbr_w
        w = nbr_w.copy()
        self.p_view[:], self.v_view[:] = p_seen, v_seen
        for i in self.mav:
            aid = self.ids[i]
            line = self.wire.down[aid]
            line.send(t, (t, p_seen[i].copy(), v_seen[i].copy()), t)
            line.deliver(t)
            ts, ps, vs = line.latest[1]  # the newest sample by when the vehicle took it
            self.p_view[i], self.v_view[i], t_state[i] = ps, vs, ts
            comp = self.comps.get(i)
            if comp is None:
                p_in[i], v_in[i] = ps, vs
            else:
                own = comp.own_state(ps, vs, ts, t, self.wire.uplink_estimate(aid))
                p_in[i], v_in[i], lead[i] = own.p, own.v, own.lead_s
        if self.zenoh:
            self._leader(t, b, lp0, lv0, lu0, graph, traj)
            self._estimates(t, nb_p, nb_v, nb_a, nbr_idx, w)
        return w

    def _leader(self, t: float, b: np.ndarray, lp0: np.ndarray, lv0: np.ndarray, lu0: np.ndarray, graph: Graph,
                traj: Trajectory) -> None:
        while self.next_leader <= t + EPS:  # the leader publishes at its own rate
            tl = self.next_leader
            sample = traj.sample(tl)
            for i, aid in enumerate(self.ids):
                if b[i] > 0 and self._active(aid, LEADER):
                    self.wire.edge(aid, LEADER).send(tl, (tl, sample), tl)
            self.next_leader += self.leader_dt
        for i, aid in enumerate(self.ids):
            if b[i] <= 0 or not self._active(aid, LEADER):
                continue
            line = self.wire.edge(aid, LEADER)
            line.deliver(t)
            if line.latest is None or t - line.latest[0] > self.timeout:
                b[i] = 0.0  # no fresh leader sample: left out, as the agent does
                continue
            tl, (p, v, u) = line.latest[1]
            comp = self.comps.get(i)
            if comp is not None:
                p, v = comp.leader_at(p, v, u, tl, t)  # carried along u0 as the agent does
            lp0[i], lv0[i], lu0[i] = p, v, u

    def _estimates(self, t: float, nb_p: np.ndarray, nb_v: np.ndarray, nb_a: np.ndarray, nbr_idx: np.ndarray,
                   w: np.ndarray) -> None:
        for i, aid in enumerate(self.ids):
            comp = self.comps.get(i)
            for slot, j in enumerate(nbr_idx[i]):
                sender = self.ids[j]
                if w[i, slot] <= 0 or not self._active(aid, sender):
                    continue
                line = self.wire.edge(aid, sender)
                line.deliver(t)
                if line.latest is None or t - line.latest[0] > self.timeout:
                    w[i, slot] = 0.0
                    continue
                stamp, p_hat, v_hat, a_hat = line.latest[1]
                c = comp.extrapolation if comp is not None else ExtrapolationLimits()
                # carried as the agent's law carries it (a_hat = 0 for order 2)
                nb_p[i, slot], nb_v[i, slot] = extrapolated(p_hat, v_hat, a_hat, sample_age(t, stamp, c.back_s, c.covered_s))
                nb_a[i, slot] = a_hat

    def publish(self, t: float, p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, graph: Graph) -> None:
        """This tick's estimates on the impaired edges (stamped with the time they are valid for)."""
        if not self.zenoh:
            return
        for i, aid in enumerate(self.ids):
            for sender in graph.in_neighbours(aid):
                if self._active(aid, sender):
                    j = graph.index(sender)
                    self.wire.edge(aid, sender).send(t, (t + self.dt, p_hat[j].copy(), v_hat[j].copy(), a_hat[j].copy()), t)

    def send_setpoints(self, t: float, eta: np.ndarray, thrust: np.ndarray, force: np.ndarray,
                       v_in: np.ndarray) -> None:
        for i in self.mav:
            aid = self.ids[i]
            if self.up_mask[i]:
                self.wire.up[aid].send(t, (eta[i].copy(), float(thrust[i])), t)
            comp = self.comps.get(i)
            if comp is not None:
                comp.sent(t, self.wire.uplink_estimate(aid), force[i], v_in[i])

    def next_arrival_step(self, physics_dt: float, min_step: int) -> int:
        """The first physics step (>= min_step) at whose start a setpoint has arrived."""
        first = min((self.wire.up[self.ids[i]].next_arrival() for i in self.mav if self.up_mask[i]), default=math.inf)
        if not math.isfinite(first):
            return 1 << 62
        return max(min_step, math.ceil(first / physics_dt - EPS))

    def arrive(self, t: float, eta_sp: np.ndarray, thrust_sp: np.ndarray) -> bool:
        """Apply the setpoints that reach their vehicle by t (the last to arrive wins, as on PX4)."""
        got = False
        for i in self.mav:
            line = self.wire.up[self.ids[i]]
            if self.up_mask[i] and line.deliver(t):
                eta_sp[i], thrust_sp[i] = line.last_arrived
                got = True
        return got
