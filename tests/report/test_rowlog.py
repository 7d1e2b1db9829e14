"""The agent's records in flight: a binary row log, turned into the CSV when the agent stops, and readable
while it is written or after its writer was killed."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from gcs.agent.offboard import Phase
from gcs.mavlink.px4 import Px4Mode
from gcs.report.records import SCHEMA, AgentRow, AgentTable, agent_csv_path, write_table
from gcs.report.rowlog import ROW_DTYPE, TEXT_BYTES, RowLog, agent_rows_path, pack_row, read_rows
from gcs.report.run_records import RunRecords


def _table(t: int, seed: int = 3) -> AgentTable:
    rng = np.random.default_rng(seed)
    v3 = lambda: rng.normal(0, 20, (t, 3))  # noqa: E731
    return AgentTable(
        t_wall=1.7e9 + np.arange(t) * 0.01, t_state=1.7e9 + np.arange(t) * 0.01 - 0.003,
        phase=np.array(["prestream"] * (t // 2) + ["flying"] * (t - t // 2)), mode=np.array(["OFFBOARD"] * t),
        armed=rng.random(t) > 0.5, engaged=rng.random(t) > 0.5, p=v3(), v=v3(), p_hat=v3(), v_hat=v3(), eta=v3(),
        eta_d=v3(), thrust=rng.random(t), state_age_ms=rng.random(t) * 5, period_ms=10 + rng.random(t),
        n_neighbours_fresh=rng.integers(0, 3, t), leader_fresh=rng.random(t) > 0.5)


def _row(table: AgentTable, k: int) -> AgentRow:
    """Row k as the agent builds it: Python scalars and (3,) arrays."""
    def value(name: str, kind: str):
        x = getattr(table, name)[k]
        return x.copy() if kind in ("xyz", "euler") else x.item()
    return AgentRow(**{name: value(name, kind) for name, kind in SCHEMA})


def _equal(a: AgentTable, b: AgentTable) -> None:
    assert len(a) == len(b)
    for name, _ in SCHEMA:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_rows_read_back_exactly_and_close_writes_the_csv_gcs_sim_writes(tmp_path):
    table = _table(300)
    table.p[3, 1], table.thrust[5], table.v_hat[7, 2], table.state_age_ms[8] = np.nan, np.inf, -np.inf, -0.0
    log = RowLog(tmp_path, 4)
    for k in range(len(table)):
        log.write(_row(table, k))
    log._file.flush()  # what the disk holds mid-flight, once the buffer has gone out
    _equal(read_rows(agent_rows_path(tmp_path, 4)), table)  # every field to the last bit
    log.close()
    assert not agent_rows_path(tmp_path, 4).exists()
    write_table(tmp_path / "sim.csv", table)
    assert agent_csv_path(tmp_path, 4).read_bytes() == (tmp_path / "sim.csv").read_bytes()


def test_a_killed_writer_leaves_its_records_readable(tmp_path):
    """A real process writes rows and dies without closing anything (os._exit): what reached the disk reads
    back, a partly written last record is left out, and RunRecords reads the row log in place of the CSV."""
    script = textwrap.dedent(f"""
        import os
        from pathlib import Path
        from tests.report.test_rowlog import _row, _table
        from gcs.report.rowlog import RowLog
        table = _table(2000)
        log = RowLog(Path({str(tmp_path)!r}), 7)
        for k in range(2000):
            log.write(_row(table, k))
        os._exit(0)
    """)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    subprocess.run([sys.executable, "-c", script], cwd=root, check=True, timeout=60)
    path = agent_rows_path(tmp_path, 7)
    assert not agent_csv_path(tmp_path, 7).exists()
    got = read_rows(path)
    assert 0 < len(got) < 2000  # the 64 KiB buffer's tail never reached the disk
    want = _table(2000)
    _equal(got, AgentTable(**{name: getattr(want, name)[:len(got)] for name, _ in SCHEMA}))
    with path.open("r+b") as fh:  # cut the last record in half
        fh.truncate(os.path.getsize(path) - ROW_DTYPE.itemsize // 2)
    assert len(read_rows(path)) == len(got) - 1
    (tmp_path / "agent_7.json").write_text("{}")
    rec = RunRecords(tmp_path)
    assert rec.has(7) and len(rec.table(7)) == len(got) - 1


def test_a_file_of_another_layout_is_refused_by_name(tmp_path):
    path = tmp_path / "agent_1.rows"
    path.write_bytes(b"agent_1.csv is not this")
    with pytest.raises(ValueError, match="agent_1.rows: not a row log"):
        read_rows(path)
    other = np.zeros(3, dtype=[("t_wall", "<f8")])
    np.save(path.with_suffix(".npy"), other)
    path.with_suffix(".npy").replace(path)
    with pytest.raises(ValueError, match="agent_1.rows: records of another layout"):
        read_rows(path)


def test_a_row_log_that_cannot_become_a_csv_is_kept(tmp_path, caplog):
    log = RowLog(tmp_path, 2)
    log.write(_row(_table(3), 0))
    agent_csv_path(tmp_path, 2).mkdir()  # the CSV's place is taken
    log.close()
    assert agent_rows_path(tmp_path, 2).exists() and "the records stay in" in caplog.text
    assert not (tmp_path / "agent_2.csv.part").exists()
    assert len(read_rows(agent_rows_path(tmp_path, 2))) == 1


def test_every_phase_and_mode_fits_its_text_field():
    names = [p.value for p in Phase] + [m.name for m in Px4Mode] + ["", "?"]
    assert max(len(n.encode()) for n in names) <= TEXT_BYTES
    row = _row(_table(2), 0)
    for name in names:
        packed = pack_row(AgentRow(**{**row.__dict__, "phase": name, "mode": name}))
        back = np.frombuffer(packed, dtype=ROW_DTYPE)
        assert back["phase"][0].decode() == name and back["mode"][0].decode() == name
