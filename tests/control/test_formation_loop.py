"""The closed loop of the paper's Sec. IV through the same functions the processes fly."""
import numpy as np

from gcs.control.formation import FormationParams, formation_tick
from gcs.control.inner_loop import InnerLoopParams, initial_state, inner_step
from gcs.scenario import load_scenario

ZERO = np.zeros((4, 3))


def test_square4_closed_loop_converges():
    s = load_scenario("configs/square4.yaml")
    veh = s.agents[0].vehicle
    fp = FormationParams(veh.model, s.control.observer, s.control.position_gains, s.control.limits, 0.0, 0.01)
    ip = InnerLoopParams.from_rates(veh.model, veh.attitude_gains, veh.command_filter, veh.physics_hz, veh.attitude_hz)
    f = s.offsets
    nbr = np.array([[np.nonzero(s.topology.w[i])[0][0]] for i in range(4)])
    w = np.ones((4, 1))
    st = initial_state(s.spawns)
    p_hat, v_hat = st.body.p.copy(), np.zeros((4, 3))
    traj = s.leader.trajectory
    per_ctrl = ip.attitude_every * 5  # 100 Hz control over 1 kHz physics
    errs = []  # at every control tick (every 10 ms)
    for k in range(8000):
        t = k * ip.physics_dt
        if k % per_ctrl == 0:
            p0, v0, _ = traj.sample(t)
            errs.append(np.linalg.norm(st.body.p - f - p0, axis=1))
            p_hat, v_hat, _, sp = formation_tick(
                p=st.body.p, v=st.body.v, p_hat=p_hat, v_hat=v_hat, offset=f, nbr_p_hat=p_hat[nbr],
                nbr_v_hat=v_hat[nbr], nbr_offset=f[nbr], w_nbrs=w, b=s.topology.b, p0=p0, v0=v0,
                engaged=np.ones(4, bool), params=fp, a_hat=ZERO, nbr_a_hat=ZERO[nbr], u0=np.zeros(3))
        st = inner_step(st, sp.eta_d, sp.thrust * veh.model.max_thrust_n, ip)
    e = np.array(errs)
    assert len(e) == 800
    assert np.all(e[300:] < 0.1), e[300:].max(axis=0)  # within 0.1 m after 3 s, paper says 4 s
    assert np.all(e[600:] < 0.05) and e[:50].max() > 0.5  # it started far from its slot
    assert np.all(st.body.p[:, 2] > 2.5)


def test_not_engaged_holds_observer_at_own_position():
    s = load_scenario("configs/square4.yaml")
    veh = s.agents[0].vehicle
    fp = FormationParams(veh.model, s.control.observer, s.control.position_gains, s.control.limits, 0.0, 0.01)
    p = np.array([4.0, 1.0, 0.0])
    p_hat, v_hat, a_hat, sp = formation_tick(
        p=p, v=np.zeros(3), p_hat=np.full(3, 9.0), v_hat=np.ones(3), offset=np.array(s.agents[0].offset_m),
        nbr_p_hat=np.zeros((1, 3)), nbr_v_hat=np.zeros((1, 3)), nbr_offset=np.zeros((1, 3)), w_nbrs=np.ones(1),
        b=np.array(1.0), p0=np.array([0, 1, 3.0]), v0=np.zeros(3), engaged=np.array(False), params=fp,
        a_hat=np.ones(3), nbr_a_hat=np.ones((1, 3)), u0=np.ones(3))
    np.testing.assert_allclose(p_hat, p)
    np.testing.assert_allclose(v_hat, 0)
    np.testing.assert_allclose(a_hat, 0)
    np.testing.assert_allclose(sp.thrust, veh.model.hover_thrust, rtol=1e-3)  # hover, level
    np.testing.assert_allclose(sp.eta_d[:2], 0, atol=1e-9)


def test_an_agent_that_hears_no_one_holds_its_slot_estimate_and_the_others_keep_theirs():
    """Agent 2 (0-based 1) lost its only in-neighbour and is not pinned: its estimate stops, while agent 1 (pinned)
    and agent 3 (a live neighbour) go on by eq. 8."""
    s = load_scenario("configs/square4.yaml")
    veh = s.agents[0].vehicle
    fp = FormationParams(veh.model, s.control.observer, s.control.position_gains, s.control.limits, 0.0, 0.01)
    f = s.offsets
    p_hat = f + np.array([0.0, 1.0, 3.0])
    v_hat = np.tile([0.5, 0.0, 0.0], (4, 1))
    w = np.array([[1.0], [0.0], [1.0], [1.0]])  # agent 2's neighbour left the observer (stale)
    b = np.array([1.0, 0.0, 0.0, 0.0])
    nbr = np.array([[1], [2], [3], [0]])
    p0, v0, _ = s.leader.trajectory.sample(0.0)
    p_next, v_next, _, _ = formation_tick(
        p=p_hat, v=v_hat, p_hat=p_hat, v_hat=v_hat, offset=f, nbr_p_hat=p_hat[nbr], nbr_v_hat=v_hat[nbr],
        nbr_offset=f[nbr], w_nbrs=w, b=b, p0=p0, v0=v0, engaged=np.ones(4, bool), params=fp, a_hat=ZERO,
        nbr_a_hat=ZERO[nbr], u0=np.zeros(3))
    np.testing.assert_allclose(p_next[1], p_hat[1])  # held: no drift at its last velocity
    np.testing.assert_allclose(v_next[1], 0.0)
    assert np.linalg.norm(p_next[2] - p_hat[2]) > 1e-4  # the others still move with their estimates
