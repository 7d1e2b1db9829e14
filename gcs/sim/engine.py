"""Offline closed loop with exactly the code the processes fly: `formation_tick` at the control
rate (zero-order hold on setpoints) over `inner_step_c` at the physics rate, per vehicle type.
A vehicle type with few agents steps each on plain floats (as the simvehicle process does); many are
stepped at once on arrays (the same law, vectorised), whichever is faster for the group size.

Optional modelled links: a setpoint delay (in physics steps) and a loss probability for setpoints
and neighbour estimates (a lost message leaves the previous value in place, as over UDP/Zenoh).
The scenario's `topology_schedule` is applied at the tick its time falls in (the processes apply it at
their next tick boundary) and its sensor noise is added to the state each controller sees (the same
distribution as the vehicle's telemetry, not the same draws).
Deterministic: the same scenario, options and seed give the same numbers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.control.formation import FormationParams, formation_tick
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, initial_state, inner_step_c
from gcs.control.graph import Graph
from gcs.control.numerics import split3
from gcs.scenario.model import Scenario, ScenarioError, VehicleSpec
from gcs.scenario.topology import scheduled_documents

from .impaired import _Impaired
from .wire import SimLinks

# Up to this many agents of one vehicle type, a Python loop over agents on floats beats one call on
# arrays of shape (n,) (numpy's per-call cost); measured with bench/bench_sim.py, see _Group.
FLOAT_LOOP_MAX_AGENTS = 16
SIM_EPOCH = 0.0  # sim time is written as wall time; the synchronised start and OFFBOARD are both at 0


@dataclass(frozen=True, kw_only=True)
class SimResult:
    t: np.ndarray  # (T,) control-tick times, s since start (the synchronised start is t = 0)
    p: np.ndarray  # (T, N, 3) world ENU, as each agent saw it (noise, link delay)
    v: np.ndarray
    p_hat: np.ndarray
    v_hat: np.ndarray
    eta: np.ndarray  # (T, N, 3) attitude
    eta_d: np.ndarray
    thrust: np.ndarray  # (T, N)
    p0: np.ndarray  # (T, 3)
    t_state: np.ndarray  # (T, N) when the state each agent used was sampled (t itself on a clean link)
    link_stats: dict  # per emulated link direction: sent, lost, ...
    a_hat: np.ndarray  # (T, N, 3) the order-3 observer's acceleration estimate (0 for order 2)
    body_p: np.ndarray  # (T, N, 3) the true state at each tick: world ENU position,
    body_v: np.ndarray  # velocity,
    body_omega: np.ndarray  # body rates (FLU); the true attitude is `eta`
    thrust_held: np.ndarray  # (T, N) the setpoint each vehicle holds after the tick (a delayed link: an older one)
    eta_held: np.ndarray  # (T, N, 3)


class _Group:
    """The agents `ix` of one vehicle type and their inner loops: one float state per agent, or one
    state of (n,) arrays for the group."""

    def __init__(self, ix: np.ndarray, spec: VehicleSpec, spawns: np.ndarray, yaw_rad: float) -> None:
        self.ix = ix
        self.params = InnerLoopParams.from_rates(spec.model, spec.attitude_gains, spec.command_filter,
                                                 spec.physics_hz, spec.attitude_hz)
        self.max_thrust_n = spec.model.max_thrust_n
        self.wind = tuple(float(w) for w in spec.wind_n) if any(spec.wind_n) else None
        self.per_agent = len(ix) <= FLOAT_LOOP_MAX_AGENTS
        if self.per_agent:
            self.states = [InnerLoopComponents.from_state(initial_state(spawns[i], yaw_rad)) for i in ix]
        else:
            self.state = InnerLoopComponents.from_state(initial_state(spawns[ix], yaw_rad))
        self.command(np.tile([0.0, 0.0, yaw_rad], (len(ix), 1)), np.zeros(len(ix)))

    def command(self, eta_sp: np.ndarray, thrust: np.ndarray) -> None:
        """Hold these setpoints ((n, 3) rad, (n,) normalised) until the next call."""
        thrust_n = thrust * self.max_thrust_n
        if self.per_agent:
            self.inputs = [(split3(e), float(t)) for e, t in zip(eta_sp, thrust_n)]
        else:
            self.inputs = [(split3(eta_sp), thrust_n)]

    def step(self, n_steps: int) -> None:
        """n_steps physics steps on the held setpoints (agent by agent: they are independent meanwhile)."""
        params, wind = self.params, self.wind
        if self.per_agent:
            states = []
            for st, (e, t) in zip(self.states, self.inputs):
                for _ in range(n_steps):
                    st = inner_step_c(st, e, t, params, wind)
                states.append(st)
            self.states = states
        else:
            (e, t), = self.inputs
            st = self.state
            for _ in range(n_steps):
                st = inner_step_c(st, e, t, params, wind)
            self.state = st

    def gather(self, attr: str) -> np.ndarray:
        """(n, 3) of body attribute `attr` (p, v, eta, omega)."""
        if self.per_agent:
            return np.array([getattr(st.body, attr) for st in self.states])
        return np.stack(getattr(self.state.body, attr), axis=-1)


def _groups(scenario: Scenario) -> list[tuple[np.ndarray, object]]:
    """Agents sharing one vehicle spec are stepped together."""
    specs: dict[object, list[int]] = {}
    for i, a in enumerate(scenario.agents):
        specs.setdefault(a.vehicle, []).append(i)
    return [(np.array(ix), spec) for spec, ix in specs.items()]


def simulate(scenario: Scenario, duration_s: float) -> SimResult:
    groups = _groups(scenario)
    physics_hz = {g[1].physics_hz for g in groups}
    if len(physics_hz) != 1:
        raise ScenarioError(f"{scenario.source}: gcs sim needs one physics_hz for all vehicles, got {sorted(physics_hz)}")
    physics_dt = 1.0 / physics_hz.pop()
    c = scenario.control
    ctrl_every = max(1, round(1.0 / (c.rate_hz * physics_dt)))
    dt_ctrl = ctrl_every * physics_dt
    n = scenario.n
    f = scenario.offsets
    schedule = _schedule(scenario)
    graph = scenario.topology
    nbr_idx, nbr_w = graph.neighbour_table()
    noise = _Noise(scenario)
    wire = SimLinks(scenario)
    impaired = _Impaired(scenario, wire, dt_ctrl)

    form = [FormationParams(s.model, c.observer, c.position_gains, c.limits, c.yaw_rad, dt_ctrl, c.observer_order,
                            c.feedforward) for _, s in groups]
    vehicles = [_Group(ix, s, scenario.spawns, c.yaw_rad) for ix, s in groups]

    def gather(attr: str) -> np.ndarray:
        out = np.zeros((n, 3))
        for g in vehicles:
            out[g.ix] = g.gather(attr)
        return out

    p_hat, v_hat, a_hat = scenario.spawns.copy(), np.zeros((n, 3)), np.zeros((n, 3))
    pub_p_hat, pub_v_hat, pub_a_hat = p_hat.copy(), v_hat.copy(), a_hat.copy()  # clean edges: last tick's estimates
    eta_sp = np.zeros((n, 3))
    eta_sp[:, 2] = c.yaw_rad
    thrust_sp = np.zeros(n)

    n_ticks = int(round(duration_s / dt_ctrl))
    rec = {k: np.zeros((n_ticks, n, 3)) for k in ("p", "v", "p_hat", "v_hat", "a_hat", "eta", "eta_d", "body_p",
                                                   "body_v", "body_omega", "eta_held")}
    rec_thrust_held = np.zeros((n_ticks, n))
    rec_thrust, rec_p0, rec_t = np.zeros((n_ticks, n)), np.zeros((n_ticks, 3)), np.zeros(n_ticks)
    rec_t_state = np.zeros((n_ticks, n))
    traj = scenario.leader.trajectory
    engaged = np.ones(n, dtype=bool)
    step = 0
    for k in range(n_ticks):
        t = k * dt_ctrl
        while schedule and t >= schedule[0][0]:
            graph = schedule.pop(0)[1]
            nbr_idx, nbr_w = graph.neighbour_table()
        p0, v0, u0 = traj.sample(t)
        # what each controller sees: its vehicle's telemetry, its neighbours' estimates, the leader
        body_p, body_v = gather("p"), gather("v")
        p_seen, v_seen = noise.apply(body_p, body_v)
        p_in, v_in, t_state, lead = p_seen.copy(), v_seen.copy(), np.full(n, t), np.zeros(n)
        nb_p, nb_v, nb_a = pub_p_hat[nbr_idx], pub_v_hat[nbr_idx], pub_a_hat[nbr_idx]
        b, lp0, lv0, lu0 = graph.b.copy(), np.tile(p0, (n, 1)), np.tile(v0, (n, 1)), np.tile(u0, (n, 1))
        w = impaired.observe(t, p_seen=p_seen, v_seen=v_seen, p_in=p_in, v_in=v_in, t_state=t_state, lead=lead,
                             nb_p=nb_p, nb_v=nb_v, nb_a=nb_a, nbr_idx=nbr_idx, nbr_w=nbr_w, b=b, lp0=lp0, lv0=lv0,
                             lu0=lu0, graph=graph, traj=traj)
        new_p_hat, new_v_hat, new_a_hat = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        new_eta, new_thrust, force = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
        for (ix, _), fp in zip(groups, form):
            ph, vh, new_a_hat[ix], sp = formation_tick(
                p=p_in[ix], v=v_in[ix], p_hat=p_hat[ix], v_hat=v_hat[ix], offset=f[ix], nbr_p_hat=nb_p[ix],
                nbr_v_hat=nb_v[ix], nbr_offset=f[nbr_idx[ix]], w_nbrs=w[ix], b=b[ix], p0=lp0[ix], v0=lv0[ix],
                engaged=engaged[ix], params=fp, lead_s=lead[ix], a_hat=a_hat[ix], nbr_a_hat=nb_a[ix], u0=lu0[ix])
            new_p_hat[ix], new_v_hat[ix], new_eta[ix], new_thrust[ix], force[ix] = ph, vh, sp.eta_d, sp.thrust, sp.force_n
        # the agents record the sample they used (the delayed one on an emulated link)
        p_rec, v_rec = (impaired.p_view, impaired.v_view) if impaired.mav else (p_seen, v_seen)
        rec["p"][k], rec["v"][k], rec["p_hat"][k], rec["v_hat"][k], rec["a_hat"][k] = p_rec, v_rec, p_hat, v_hat, a_hat
        rec["eta"][k], rec["eta_d"][k], rec_thrust[k], rec_p0[k], rec_t[k] = gather("eta"), new_eta, new_thrust, p0, t
        rec_t_state[k] = t_state
        rec["body_p"][k], rec["body_v"][k], rec["body_omega"][k] = body_p, body_v, gather("omega")
        p_hat, v_hat, a_hat = new_p_hat, new_v_hat, new_a_hat
        pub_p_hat, pub_v_hat, pub_a_hat = p_hat.copy(), v_hat.copy(), a_hat.copy()
        impaired.publish(t, p_hat, v_hat, a_hat, graph)
        # setpoints: on a clean link they act at once; on an emulated one when they arrive
        clean = ~impaired.up_mask
        eta_sp[clean], thrust_sp[clean] = new_eta[clean], new_thrust[clean]
        impaired.send_setpoints(t, new_eta, new_thrust, force, v_in)
        rec["eta_held"][k], rec_thrust_held[k] = eta_sp, thrust_sp
        for g in vehicles:
            g.command(eta_sp[g.ix], thrust_sp[g.ix])
        tick_end = step + ctrl_every
        while step < tick_end:
            if impaired.arrive(step * physics_dt, eta_sp, thrust_sp):
                for g in vehicles:
                    g.command(eta_sp[g.ix], thrust_sp[g.ix])
            upto = min(tick_end, impaired.next_arrival_step(physics_dt, step + 1))
            for g in vehicles:
                g.step(upto - step)
            step = upto
    return SimResult(t=rec_t, p=rec["p"], v=rec["v"], p_hat=rec["p_hat"], v_hat=rec["v_hat"], eta=rec["eta"],
                     eta_d=rec["eta_d"], thrust=rec_thrust, p0=rec_p0, t_state=rec_t_state, link_stats=wire.stats(),
                     a_hat=rec["a_hat"], body_p=rec["body_p"], body_v=rec["body_v"], body_omega=rec["body_omega"],
                     thrust_held=rec_thrust_held, eta_held=rec["eta_held"])


def _schedule(scenario: Scenario) -> list[tuple[float, Graph]]:
    """(time, graph) of each scheduled change, built as the launcher builds them."""
    for k, change in enumerate(scenario.topology_schedule):
        if "observer_gains" in change.edit:
            raise ScenarioError(f"{scenario.source}: topology_schedule[{k}].observer_gains: gcs sim runs one set of "
                                "observer gains per vehicle type; per-agent gains need gcs up")
    return [(t, doc.graph) for t, doc in scheduled_documents(scenario)]


class _Noise:
    """The vehicles' telemetry noise on the state each controller sees (vehicle.noise of each agent)."""

    def __init__(self, scenario: Scenario) -> None:
        self.sigma_p = np.array([a.vehicle.noise.position_m for a in scenario.agents])[:, None]
        self.sigma_v = np.array([a.vehicle.noise.velocity_mps for a in scenario.agents])[:, None]
        self.on = bool(np.any(self.sigma_p > 0) or np.any(self.sigma_v > 0))
        seed = scenario.agents[0].vehicle.noise.seed if scenario.agents else 0
        self.rng = np.random.default_rng(seed)

    def apply(self, p: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.on:
            return p, v
        return (p + self.sigma_p * self.rng.standard_normal(p.shape),
                v + self.sigma_v * self.rng.standard_normal(v.shape))
