"""What `gcs up` tells the user when the machine did not keep real time, and how it groups repeated warnings."""
from gcs.bus.messages import AgentStatus
from gcs.launcher import warning_rows
from gcs.report.summary import behind_real_time, format_table


def _agent(i: int, hz: float, skipped: int = 0) -> dict:
    return {"id": i, "settle_time_0p1_s": 1.8, "settle_time_0p05_s": 2.1, "steady_rms_m": 0.01, "steady_max_m": 0.03,
            "observer_rms_m": 0.01, "loop_hz": hz, "loop_period_p99_ms": 10.3, "dropped_messages": 0,
            "skipped_ticks": skipped}


def _summary(agents: list[dict], clock: str | None = "real time", rate: float | None = 100.0) -> dict:
    s = {"agents": agents, "failures": {}, "passed": True}
    if clock is not None:
        s["clock"] = {"kind": clock}
    if rate is not None:
        s["control_rate_hz"] = rate
    return s


def test_loops_at_the_control_rate_say_nothing():
    assert behind_real_time({1: 100.0, 2: 99.7, 3: 98.1, 4: None}, 100.0) is None


def test_slow_loops_are_named_with_their_rates_and_skips():
    note = behind_real_time({1: 100.0, 2: 91.8, 3: 89.1, 4: 90.0, 6: 92.0}, 100.0, skipped=191)
    assert note.startswith("NOT REAL TIME: 4 agents (2-4,6) looped at 89.1-92.0 Hz of 100 Hz, up to 191 ticks skipped")
    assert "--lockstep" in note
    assert behind_real_time({7: 45.0}, 50.0).startswith("NOT REAL TIME: agent 7 looped at 45.0 Hz of 50 Hz:")


def test_the_final_table_says_it_for_a_real_time_run_only():
    slow = [_agent(1, 100.0), _agent(2, 88.0, skipped=40)]
    assert "NOT REAL TIME: agent 2 looped at 88.0 Hz of 100 Hz, up to 40 ticks skipped" in format_table(_summary(slow))
    assert "NOT REAL TIME" not in format_table(_summary(slow, clock="lockstep"))  # simulated time keeps its rate
    assert "NOT REAL TIME" not in format_table(_summary(slow, rate=None))  # a run from before the rate was recorded
    assert "NOT REAL TIME" not in format_table(_summary([_agent(1, 100.0), _agent(2, 99.6, skipped=6)]))


def _status(warnings: dict[str, int]) -> AgentStatus:
    return AgentStatus(seq=1, t=0.0, phase="flying", mode="OFFBOARD", armed=True, p=[0.0] * 3, v=[0.0] * 3,
                       p_hat=[0.0] * 3, engaged_t=0.0, loop_hz=100.0, loop_period_p99_ms=10.0, warnings=warnings)


def test_a_hosts_agents_with_the_same_warnings_get_one_line():
    late = {"gcs.agent.pacer: the loop is %.0f ms past": 4}
    statuses = {i: _status(late) for i in range(33, 65)}
    statuses.update({1: _status({}), 2: None, 3: _status({"x": 9, "y": 2})})
    rows = warning_rows(statuses, first=3)
    assert rows == ["agents 33-64: 4 warnings of 1 kind(s), only the first 3 of each logged "
                    "(most: gcs.agent.pacer: the loop is %.0f ms past)",
                    "agent 3: 9 warnings of 1 kind(s), only the first 3 of each logged (most: x)"]
