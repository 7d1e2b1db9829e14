"""Every run's records in one agents.npz (a long table: the CSV's columns plus `agent`), read back through the same
schema as the per-agent CSVs; a large gcs sim swarm keeps it alone; the (T, N) layout of older runs still reads."""
import numpy as np
import pytest

from gcs.scenario.records import COLUMNS, SCHEMA, AgentTable
from gcs.scenario.run_records import COLUMNAR_FILE, COLUMNAR_MIN_AGENTS, RunRecords, write_run_records


def _table(rng: np.random.Generator, t: int) -> AgentTable:
    v3 = lambda: rng.normal(0, 20, (t, 3))  # noqa: E731
    return AgentTable(
        t_wall=1.7e9 + np.arange(t) * 0.01, t_state=1.7e9 + np.arange(t) * 0.01 - 0.003,
        phase=np.array(["prestream"] * (t // 2) + ["flying"] * (t - t // 2)), mode=np.array(["OFFBOARD"] * t),
        armed=rng.random(t) > 0.5, engaged=rng.random(t) > 0.5, p=v3(), v=v3(), p_hat=v3(), v_hat=v3(), eta=v3(),
        eta_d=v3(), thrust=rng.random(t), state_age_ms=rng.random(t) * 5, period_ms=10 + rng.random(t),
        n_neighbours_fresh=rng.integers(0, 3, t), leader_fresh=rng.random(t) > 0.5)


def _equal(a: AgentTable, b: AgentTable) -> None:
    for name, kind in SCHEMA:
        x, y = getattr(a, name), getattr(b, name)
        if kind == "s" or x.dtype == bool or name in ("t_wall", "t_state"):
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:  # float32 on disk: ~7 significant digits
            np.testing.assert_allclose(x, y, rtol=2e-7, atol=1e-12, err_msg=name)


def test_a_large_swarm_reads_back_as_written(tmp_path):
    rng = np.random.default_rng(5)
    ids = list(range(1, COLUMNAR_MIN_AGENTS + 1))
    tables = {i: _table(rng, 50) for i in ids}
    write_run_records(tmp_path, tables, {i: {"id": i, "final_phase": "done"} for i in ids})
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([COLUMNAR_FILE, "agents.json"])
    rec = RunRecords(tmp_path)
    for i in (1, 33, ids[-1]):
        assert rec.has(i)
        _equal(tables[i], rec.table(i))
        assert rec.facts(i) == {"id": i, "final_phase": "done"}
    assert not rec.has(ids[-1] + 1)
    with np.load(tmp_path / COLUMNAR_FILE) as data:
        assert data["p_x"].dtype == np.float32 and data["phase"].dtype == np.uint8 and data["t_wall"].dtype == np.float64
        assert len(data["agent"]) == 50 * len(ids) and set(data.files) >= {"agent", *COLUMNS}


def test_a_small_swarm_keeps_a_csv_per_agent(tmp_path):
    rng = np.random.default_rng(6)
    tables = {i: _table(rng, 20) for i in (1, 2)}
    write_run_records(tmp_path, tables, {i: {"id": i} for i in (1, 2)})
    assert (tmp_path / "agent_1.csv").exists() and (tmp_path / COLUMNAR_FILE).exists()  # the CSVs and the companion
    rec = RunRecords(tmp_path)
    np.testing.assert_allclose(rec.table(2).p, tables[2].p, atol=1e-6)  # CSV keeps 6 decimals
    assert rec.facts(2) == {"id": 2}


def test_the_companion_is_one_table_pandas_style_at_any_size(tmp_path):
    """What the docs' snippet does: every column a flat array of one length, the CSV's names plus `agent`."""
    rng = np.random.default_rng(8)
    tables = {3: _table(rng, 7), 5: _table(rng, 11)}  # agents of different lengths (one died early, in gcs up)
    write_run_records(tmp_path, tables, {3: {}, 5: {}})
    with np.load(tmp_path / COLUMNAR_FILE) as data:
        flat = {k: data[k] for k in data.files if not k.endswith("__names")}
        names = data["phase__names"]
    assert {len(v) for v in flat.values()} == {18} and list(flat["agent"]) == [3] * 7 + [5] * 11
    np.testing.assert_allclose(flat["p_y"][7:], tables[5].p[:, 1], rtol=1e-6)
    assert list(names[flat["phase"][:7]]) == list(tables[3].phase)


def test_a_run_of_the_older_layout_still_reads(tmp_path):
    """(T, N) arrays with `ids`, as gcs sim wrote large swarms before the long table."""
    rng = np.random.default_rng(2)
    tables = {i: _table(rng, 12) for i in (1, 2)}
    cols = {}
    for name, kind in SCHEMA:
        col = np.stack([np.asarray(getattr(tables[a], name)) for a in (1, 2)], axis=1)
        if kind == "s":
            names, codes = np.unique(col, return_inverse=True)
            cols[name], cols[name + "__names"] = codes.reshape(col.shape).astype(np.uint8), names
        else:
            cols[name] = col
    np.savez(tmp_path / COLUMNAR_FILE, ids=np.array([1, 2]), **cols)
    _equal(tables[2], RunRecords(tmp_path).table(2))


def test_rows_written_one_per_tick_match_the_table_written_at_once(tmp_path):
    """The agent's RowWriter (one format string per row, as it flies) and gcs sim's write_table give the same file, byte for
    byte, non-finite values as "nan" in both."""
    from gcs.scenario.records import AgentRow, RowWriter, read_table, write_table
    rng = np.random.default_rng(9)
    table = _table(rng, 40)
    table.p[3, 1], table.thrust[5], table.v_hat[7, 2], table.state_age_ms[8] = np.nan, np.inf, -np.inf, -0.0
    w = RowWriter(tmp_path / "rows.csv")
    for k in range(40):
        w.write(AgentRow(**{name: getattr(table, name)[k] for name, _ in SCHEMA}))
    w.close()
    write_table(tmp_path / "table.csv", table)
    assert (tmp_path / "rows.csv").read_bytes() == (tmp_path / "table.csv").read_bytes()
    back = read_table(tmp_path / "rows.csv")
    assert np.isnan(back.p[3, 1]) and np.isnan(back.thrust[5]) and np.isnan(back.v_hat[7, 2])


def test_the_csv_format_is_fixed_to_the_character(tmp_path):
    """Six decimals, 0/1 for flags, every non-finite value as "nan", -0.0 kept as written."""
    from gcs.scenario.records import COLUMNS, read_table, write_table
    one = lambda *x: np.array([x if len(x) > 1 else x[0]])  # noqa: E731
    table = AgentTable(
        t_wall=one(1700000000.0123456), t_state=one(1699999999.5), phase=one("flying"), mode=one("OFFBOARD"),
        armed=one(True), engaged=one(False), p=one(1.0, -2.5, np.nan), v=one(np.inf, -np.inf, -0.0),
        p_hat=one(1e-9, 123456.7890125, 0.0), v_hat=one(0.0, 0.0, 0.0), eta=one(0.1, 0.2, 0.3),
        eta_d=one(0.0, 0.0, 0.0), thrust=one(np.nan), state_age_ms=one(3.25), period_ms=one(10.0),
        n_neighbours_fresh=one(2), leader_fresh=one(True))
    write_table(tmp_path / "a.csv", table)
    assert (tmp_path / "a.csv").read_text().splitlines() == [
        ",".join(COLUMNS),
        "1700000000.012346,1699999999.500000,flying,OFFBOARD,1,0,1.000000,-2.500000,nan,nan,nan,-0.000000,"
        "0.000000,123456.789012,0.000000,0.000000,0.000000,0.000000,0.100000,0.200000,0.300000,0.000000,0.000000,"
        "0.000000,nan,3.250000,10.000000,2,1"]
    back = read_table(tmp_path / "a.csv")
    assert np.isnan(back.thrust[0]) and np.isnan(back.v[0, 0]) and back.phase[0] == "flying" and back.armed[0]
    assert not (tmp_path / "a.csv.part").exists()


def test_a_long_table_is_written_in_chunks_and_reads_back(tmp_path, monkeypatch):
    from gcs.scenario import records
    monkeypatch.setattr(records, "CHUNK_ROWS", 7)
    table = _table(np.random.default_rng(9), 40)
    table.thrust[5] = np.inf
    records.write_table(tmp_path / "t.csv", table)
    back = records.read_table(tmp_path / "t.csv")
    assert len(back) == 40 and np.isnan(back.thrust[5])
    back.thrust[5] = table.thrust[5] = 0.0
    for name, kind in SCHEMA:
        if kind == "s":
            np.testing.assert_array_equal(getattr(back, name), getattr(table, name), err_msg=name)
        else:
            np.testing.assert_allclose(getattr(back, name), getattr(table, name), atol=5e-7, err_msg=name)


def test_a_columnar_run_reads_without_its_facts_and_a_broken_one_is_named(tmp_path):
    from gcs.scenario.run_records import FACTS_FILE
    rng = np.random.default_rng(4)
    write_run_records(tmp_path, {i: _table(rng, 30) for i in (1, 2)}, {1: {}, 2: {}}, per_agent=False)
    (tmp_path / FACTS_FILE).unlink()
    assert len(RunRecords(tmp_path).table(2)) == 30  # the tables alone (a replay) need no agents.json
    (tmp_path / COLUMNAR_FILE).write_bytes((tmp_path / COLUMNAR_FILE).read_bytes()[:300])
    with pytest.raises(ValueError, match="agents.npz: cannot be read"):
        RunRecords(tmp_path)
