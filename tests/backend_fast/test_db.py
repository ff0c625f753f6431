"""backend.db on a real SQLite file, without the service: the schema's checks, transactions
and savepoints, the queries' order and filters, history and checkpoints. Fast enough for
`make mutants`."""

from __future__ import annotations

import json
import math
import sqlite3
import threading

import numpy as np
import pytest

from backend.db import ACTIVE_STATUSES, SCHEMA_VERSION, STATUSES, TERMINAL_STATUSES, Database, backup_file


@pytest.fixture
def db(tmp_path):
    database = Database(tmp_path / "nested" / "folder" / "helitune.sqlite3")  # folders are created
    yield database
    database.close()


def _request(**overrides):
    return {"algorithm": "pso", "iterations": 10, "label": None} | overrides


def _item(iteration, best_cost=1.0, raced=0, mean_is_bound=False):
    return {"iteration": iteration, "best_cost": best_cost, "mean_cost": 2.0 * iteration, "nfev": 8 * iteration,
            "elapsed": 0.1 * iteration, "t": 1000.0 + iteration, "raced": raced, "mean_is_bound": mean_is_bound}


def test_statuses_split_into_active_and_terminal():
    assert set(ACTIVE_STATUSES) | set(TERMINAL_STATUSES) == set(STATUSES)
    assert not set(ACTIVE_STATUSES) & set(TERMINAL_STATUSES)


def test_a_new_file_gets_the_schema_wal_and_foreign_keys(db, tmp_path):
    conn = db._conn
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert conn.execute("PRAGMA synchronous").fetchone()[0] == 1  # NORMAL
    assert conn.execute("PRAGMA busy_timeout").fetchone()[0] == 5000
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert db.path == tmp_path / "nested" / "folder" / "helitune.sqlite3" and db.path.exists()
    tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    assert {"jobs", "iterations", "checkpoints"} <= tables


def test_reopening_keeps_everything_and_an_unknown_version_is_refused(tmp_path):
    path = tmp_path / "helitune.sqlite3"
    first = Database(path)
    job_id = first.create_job(_request(), 1.0, label="kept")["id"]
    first.close()
    again = Database(path)
    assert again.get_job(job_id)["label"] == "kept"
    again.close()
    with sqlite3.connect(path) as conn:
        conn.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    with pytest.raises(RuntimeError, match=f"schema version {SCHEMA_VERSION + 1}, this service knows"):
        Database(path)
    memory = Database(":memory:")  # no folder to make
    assert memory.create_job(_request(), 1.0)["id"] == 1
    memory.close()


def test_create_job_stores_the_request_and_starts_queued(db):
    row = db.create_job(_request(seed=3), 12.5, label="first")
    assert (row["status"], row["iterations"], row["iteration"], row["nfev"], row["label"], row["created_at"]) == \
        ("queued", 10, 0, 0, "first", 12.5)
    assert row["cancel_requested"] == 0 and row["best_cost"] is None and row["resumed_from"] is None
    assert json.loads(row["request"]) == _request(seed=3)  # as given: the label lives in its column
    assert db.create_job(_request(), 13.0)["id"] == row["id"] + 1
    with pytest.raises(ValueError):  # NaN is not JSON: refused, not stored as a string
        db.create_job(_request(x=math.nan), 14.0)
    assert db.list_jobs()[1] == 2


def test_the_schema_refuses_corrupt_rows(db):
    job_id = db.create_job(_request(seed=1), 1.0)["id"]
    for values in ({"status": "paused"}, {"iteration": 11}, {"iteration": -1}, {"nfev": -1},
                   {"cancel_requested": 2}, {"label": "x" * 201}):
        with pytest.raises(sqlite3.IntegrityError):
            db.update_job(job_id, **values)
    with pytest.raises(sqlite3.IntegrityError):
        db._conn.execute("UPDATE jobs SET request = 'not json' WHERE id = ?", (job_id,))
    with pytest.raises(ValueError, match="not a job column: \\['id'\\]"):
        db.update_job(job_id, id=5)
    with pytest.raises(sqlite3.IntegrityError):
        db.add_iterations(job_id, [_item(0)])
    with pytest.raises(sqlite3.IntegrityError):  # foreign key
        db.add_iterations(job_id + 1, [_item(1)])
    assert json.loads(db.get_job(job_id)["request"])["seed"] == 1
    assert db.get_job(job_id)["status"] == "queued" and db.history(job_id) == []


def test_update_job_writes_only_the_named_columns_and_best_params_as_json(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    db.update_job(job_id, status="running", iteration=3, best_params={"K_p": 1.5}, worker_pid=77)
    row = db.get_job(job_id)
    assert (row["status"], row["iteration"], row["worker_pid"], row["nfev"]) == ("running", 3, 77, 0)
    assert json.loads(row["best_params"]) == {"K_p": 1.5}
    db.update_job(job_id, best_params=None, worker_pid=None)
    row = db.get_job(job_id)
    assert row["best_params"] is None and row["worker_pid"] is None and row["iteration"] == 3
    assert db.get_job(job_id + 100) is None


def test_listing_is_newest_first_filtered_and_paged_and_recovery_order_is_oldest_first(db):
    ids = [db.create_job(_request(), float(i))["id"] for i in range(6)]
    for job_id in ids[::2]:
        db.update_job(job_id, status="completed")
    db.update_job(ids[1], status="running")
    rows, total = db.list_jobs()
    assert total == 6 and [r["id"] for r in rows] == ids[::-1]
    rows, total = db.list_jobs(["completed"], offset=1, limit=1)
    assert total == 3 and [r["id"] for r in rows] == [ids[2]]
    rows, total = db.list_jobs(["queued", "running"], limit=50)
    assert total == 3 and [r["id"] for r in rows] == [ids[5], ids[3], ids[1]]
    assert [r["id"] for r in db.list_jobs(limit=2)[0]] == [ids[5], ids[4]]
    assert [r["id"] for r in db.jobs_with_status("queued", "running")] == [ids[1], ids[3], ids[5]]
    assert [r["id"] for r in db.jobs_with_status("running")] == [ids[1]]
    assert (db.count_status("completed"), db.count_status("queued"), db.count_status("failed")) == (3, 2, 0)


def test_history_is_ordered_replaced_on_resume_and_truncated_after_an_iteration(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    other = db.create_job(_request(), 2.0)["id"]
    db.add_iterations(job_id, [_item(3), _item(1), _item(2)])
    db.add_iterations(other, [_item(1, best_cost=9.0)])
    assert db.history(job_id) == [_item(1), _item(2), _item(3)]
    db.add_iterations(job_id, [_item(2, best_cost=0.5)])  # a resumed run reports iteration 2 again
    assert [i["best_cost"] for i in db.history(job_id)] == [1.0, 0.5, 1.0]
    db.truncate_history(job_id, 2)
    assert [i["iteration"] for i in db.history(job_id)] == [1, 2]
    db.truncate_history(job_id, 0)
    assert db.history(job_id) == [] and db.history(other) == [_item(1, best_cost=9.0)]


def test_checkpoints_are_one_per_job_replaced_and_deleted(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    other = db.create_job(_request(), 2.0)["id"]
    assert db.load_checkpoint(job_id) is None
    db.save_checkpoint(job_id, 2, b"two", 5.0)
    db.save_checkpoint(job_id, 4, b"four", 6.0)
    db.save_checkpoint(other, 1, b"one", 7.0)
    assert db.load_checkpoint(job_id) == (4, b"four") and db.load_checkpoint(other) == (1, b"one")
    assert db._conn.execute("SELECT saved_at FROM checkpoints WHERE job_id = ?", (job_id,)).fetchone()[0] == 6.0
    db.delete_checkpoint(job_id)
    assert db.load_checkpoint(job_id) is None and db.load_checkpoint(other) == (1, b"one")


def test_deleting_a_job_deletes_its_history_and_checkpoint(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    db.add_iterations(job_id, [_item(1)])
    db.save_checkpoint(job_id, 1, b"s", 1.0)
    with db.transaction() as conn:
        conn.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
    assert db.history(job_id) == [] and db.load_checkpoint(job_id) is None


def test_a_transaction_commits_once_at_the_outermost_block_and_rolls_back_whole(db, tmp_path):
    job_id = db.create_job(_request(), 1.0)["id"]
    with db.transaction():
        db.update_job(job_id, iteration=1)
        with db.transaction():
            db.update_job(job_id, iteration=2)
        # not committed yet: another connection still sees the old value
        with sqlite3.connect(db.path) as reader:
            assert reader.execute("SELECT iteration FROM jobs WHERE id = ?", (job_id,)).fetchone()[0] == 0
    assert db.get_job(job_id)["iteration"] == 2
    with pytest.raises(KeyError):
        with db.transaction():
            db.update_job(job_id, iteration=5)
            with db.transaction():
                db.update_job(job_id, nfev=5)
                raise KeyError("boom")
    assert (db.get_job(job_id)["iteration"], db.get_job(job_id)["nfev"]) == (2, 0)
    assert db._depth == 0
    db.update_job(job_id, iteration=3)  # the connection is usable again
    assert db.get_job(job_id)["iteration"] == 3


def test_a_savepoint_undoes_only_its_own_block(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    with db.transaction():
        db.add_iterations(job_id, [_item(1)])
        with pytest.raises(RuntimeError):
            with db.savepoint():
                db.add_iterations(job_id, [_item(2)])
                raise RuntimeError("bad event")
        with db.savepoint():
            db.add_iterations(job_id, [_item(3)])
    assert [i["iteration"] for i in db.history(job_id)] == [1, 3]
    assert db._depth == 0


def test_the_store_can_be_used_from_several_threads(db):
    job_id = db.create_job(_request(iterations=1000), 1.0)["id"]
    errors = []

    def write(start):
        try:
            for i in range(start, start + 50):
                with db.transaction():
                    db.add_iterations(job_id, [_item(i)])
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(1 + 50 * k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == [] and [i["iteration"] for i in db.history(job_id)] == list(range(1, 201))


def test_non_finite_best_params_are_refused_before_sqlite_sees_them(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    with pytest.raises(ValueError, match="not JSON compliant"):
        db.update_job(job_id, best_params={"K_p": math.nan})
    assert db.get_job(job_id)["best_params"] is None


def test_a_page_holds_fifty_jobs_unless_asked_otherwise(db):
    for i in range(51):
        db.create_job(_request(), float(i))
    rows, total = db.list_jobs()
    assert total == 51 and len(rows) == 50 and rows[0]["id"] == 51


def test_attempts_are_stored_as_json_and_read_back(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    assert json.loads(db.get_job(job_id)["attempts"]) == []  # the column's default
    attempts = [{"started_at": 5.0, "ended": "worker died", "pid": 41}]
    db.update_job(job_id, attempts=attempts)
    assert json.loads(db.get_job(job_id)["attempts"]) == attempts
    with pytest.raises(ValueError, match="not JSON compliant"):
        db.update_job(job_id, attempts=[{"started_at": math.inf}])
    assert json.loads(db.get_job(job_id)["attempts"]) == attempts


def test_count_active_counts_one_clients_queued_and_running_jobs(db):
    for status, client in [("queued", "a"), ("running", "a"), ("completed", "a"), ("failed", "a"),
                           ("queued", "b"), ("running", None)]:
        job_id = db.create_job(_request(), 1.0, client=client)["id"]
        db.update_job(job_id, status=status)
    assert (db.count_active("a"), db.count_active("b"), db.count_active("c")) == (2, 1, 0)
    assert db.get_job(1)["client"] == "a"


def test_prune_deletes_only_finished_jobs_that_ended_before_the_time_with_their_rows(db):
    kept, pruned = [], []
    for status in STATUSES:
        for finished_at in (10.0, 20.0, None):
            job_id = db.create_job(_request(), 1.0)["id"]
            db.update_job(job_id, status=status, finished_at=finished_at)
            db.add_iterations(job_id, [_item(1)])
            db.save_checkpoint(job_id, 1, b"s", 1.0)
            old = status in TERMINAL_STATUSES and finished_at is not None and finished_at < 20.0
            (pruned if old else kept).append(job_id)
    assert db.prune(before=20.0) == len(pruned) == len(TERMINAL_STATUSES)
    left = {row["id"] for row in db.list_jobs(limit=100)[0]}
    assert left == set(kept)
    assert all(db.history(j) == [] and db.load_checkpoint(j) is None for j in pruned)
    assert all(db.history(j) and db.load_checkpoint(j) for j in kept)
    assert db.prune(before=20.0) == 0


def test_a_version_1_file_is_migrated_in_place_keeping_its_jobs(tmp_path):
    path = tmp_path / "v1.sqlite3"
    with sqlite3.connect(path) as conn:  # the schema before attempts and client existed
        conn.executescript(
            "CREATE TABLE jobs (id INTEGER PRIMARY KEY AUTOINCREMENT, label TEXT, status TEXT NOT NULL, "
            "request TEXT NOT NULL, iterations INTEGER NOT NULL, iteration INTEGER NOT NULL DEFAULT 0, "
            "best_cost REAL, best_params TEXT, nfev INTEGER NOT NULL DEFAULT 0, elapsed REAL, "
            "created_at REAL NOT NULL, started_at REAL, finished_at REAL, error TEXT, message TEXT, "
            "worker_pid INTEGER, cancel_requested INTEGER NOT NULL DEFAULT 0, resumed_from INTEGER);"
            "INSERT INTO jobs (label, status, request, iterations, created_at) "
            "VALUES ('old', 'completed', '{\"iterations\": 3}', 3, 1.0);"
            "PRAGMA user_version=1;")
    db = Database(path)
    row = db.get_job(1)
    assert (row["label"], row["status"], json.loads(row["attempts"]), row["client"]) == ("old", "completed", [], None)
    assert db._conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    db.update_job(1, attempts=[{"n": 1}])
    assert db.create_job(_request(), 2.0, client="me")["client"] == "me"
    db.close()


def test_backup_file_copies_what_is_committed_and_counts_the_jobs(db, tmp_path):
    first = db.create_job(_request(), 1.0, label="one")["id"]
    db.add_iterations(first, [_item(1), _item(2)])
    db.create_job(_request(), 2.0, label="two")
    target = tmp_path / "made" / "for" / "backup.sqlite3"
    with db.transaction():
        db.update_job(first, label="not committed")
        assert backup_file(db.path, target) == 2
    copy = Database(target)
    assert [row["label"] for row in copy.list_jobs()[0]] == ["two", "one"]
    assert copy.history(first) == [_item(1), _item(2)]
    copy.close()
    with pytest.raises(sqlite3.OperationalError):  # read-only: a missing source is not created
        backup_file(tmp_path / "absent.sqlite3", tmp_path / "x.sqlite3")
    assert not (tmp_path / "absent.sqlite3").exists()


def test_evaluations_are_kept_in_order_replaced_on_resume_and_capped(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    other = db.create_job(_request(), 2.0)["id"]
    empty = db.evaluations(job_id)
    assert [a.shape for a in empty] == [(0,), (0,), (0, 0), (0,)] and empty.params.dtype == np.dtype("<f4")
    first = np.arange(6, dtype=float).reshape(3, 2) + 0.25
    assert db.add_evaluations(job_id, 1, first, np.array([3.0, 1.0, 2.0])) == 3
    assert db.add_evaluations(job_id, 2, first + 10, np.array([0.5, 0.7, 0.9])) == 3
    assert db.add_evaluations(other, 1, first[:1] * 0, np.array([9.0])) == 1
    iterations, costs, params, raced = db.evaluations(job_id)
    assert iterations.tolist() == [1, 1, 1, 2, 2, 2] and costs.tolist() == [3.0, 1.0, 2.0, 0.5, 0.7, 0.9]
    assert raced.dtype == bool and not raced.any()  # no flags given: none raced
    assert params.dtype == np.dtype("<f4") and params.shape == (6, 2)
    assert params.tolist() == np.vstack([first, first + 10]).astype(np.float32).tolist()
    assert db.evaluations(job_id, limit=2)[1].tolist() == [3.0, 1.0]
    # a resumed run re-reports iteration 2: its rows are replaced, not added
    assert db.add_evaluations(job_id, 2, first[:2] + 20, np.array([0.1, 0.2])) == 2
    iterations, costs, params, _ = db.evaluations(job_id)
    assert iterations.tolist() == [1, 1, 1, 2, 2] and costs.tolist() == [3.0, 1.0, 2.0, 0.1, 0.2]
    assert params[-1].tolist() == (first[1] + 20).astype(np.float32).tolist()
    # the cap keeps the first candidates of the job, then none
    assert db.add_evaluations(job_id, 3, first, np.array([4.0, 5.0, 6.0]), cap=7) == 2
    assert db.add_evaluations(job_id, 4, first, np.array([7.0, 8.0, 9.0]), cap=7) == 0
    assert db.evaluations(job_id)[1].tolist() == [3.0, 1.0, 2.0, 0.1, 0.2, 4.0, 5.0]
    assert db.evaluations(other)[1].tolist() == [9.0]
    with db.transaction() as conn:
        conn.execute("DELETE FROM jobs WHERE id = ?", (job_id,))
    assert db.evaluations(job_id)[0].size == 0 and db.evaluations(other)[0].size == 1


V4_TABLES = """
CREATE TABLE jobs (id INTEGER PRIMARY KEY AUTOINCREMENT, label TEXT, status TEXT NOT NULL, request TEXT NOT NULL,
    iterations INTEGER NOT NULL, iteration INTEGER NOT NULL DEFAULT 0, best_cost REAL, best_params TEXT,
    nfev INTEGER NOT NULL DEFAULT 0, elapsed REAL, created_at REAL NOT NULL, started_at REAL, finished_at REAL,
    error TEXT, message TEXT, worker_pid INTEGER, cancel_requested INTEGER NOT NULL DEFAULT 0, resumed_from INTEGER,
    attempts TEXT NOT NULL DEFAULT '[]', client TEXT);
CREATE TABLE iterations (job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE, iteration INTEGER NOT NULL,
    best_cost REAL NOT NULL, mean_cost REAL NOT NULL, nfev INTEGER NOT NULL, elapsed REAL NOT NULL, t REAL NOT NULL,
    PRIMARY KEY (job_id, iteration)) WITHOUT ROWID;
INSERT INTO jobs (label, status, request, iterations, iteration, nfev, created_at)
    VALUES ('old', 'completed', '{"spec_version": 2, "algorithm": "pso", "iterations": 2}', 2, 2, 16, 1.0);
INSERT INTO iterations VALUES (1, 1, 0.5, 0.9, 8, 0.1, 1001.0), (1, 2, 0.4, 0.7, 16, 0.2, 1002.0);
"""
V4_EVALUATIONS = """
CREATE TABLE evaluations (job_id INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE, seq INTEGER NOT NULL,
    iteration INTEGER NOT NULL, cost REAL NOT NULL, params BLOB NOT NULL, PRIMARY KEY (job_id, seq)) WITHOUT ROWID;
INSERT INTO evaluations VALUES (1, 0, 1, 0.5, x'0000803f'), (1, 1, 1, 0.6, x'00000040');
"""


@pytest.mark.parametrize("with_evaluations", [True, False])
def test_a_version_4_file_gains_the_racing_columns_and_its_rows_read_as_not_raced(tmp_path, with_evaluations):
    path = tmp_path / "v4.sqlite3"
    with sqlite3.connect(path) as conn:  # schema 4: no raced, mean_is_bound, nraced (evaluations maybe absent)
        conn.executescript(V4_TABLES + (V4_EVALUATIONS if with_evaluations else "") + "PRAGMA user_version=4;")
    db = Database(path)
    assert db._conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert db.get_job(1)["nraced"] == 0 and db.get_job(1)["label"] == "old"
    assert [(i["best_cost"], i["raced"], i["mean_is_bound"]) for i in db.history(1)] == \
        [(0.5, 0, False), (0.4, 0, False)]
    iterations, costs, params, raced = db.evaluations(1)
    if with_evaluations:  # the rows stored before racing: kept, none raced
        assert costs.tolist() == [0.5, 0.6] and params.tolist() == [[1.0], [2.0]] and raced.tolist() == [False, False]
    else:
        assert costs.size == 0
    # new rows carry their flags
    db.add_iterations(1, [_item(3, raced=4, mean_is_bound=True)])
    assert db.history(1)[-1] == _item(3, raced=4, mean_is_bound=True)
    db.add_evaluations(1, 3, np.array([[3.0], [4.0]]), np.array([0.3, 0.9]), np.array([False, True]))
    assert db.evaluations(1).raced.tolist()[-2:] == [False, True]
    db.update_job(1, nraced=4)
    assert db.get_job(1)["nraced"] == 4
    db.close()


def test_the_racing_columns_refuse_what_racing_cannot_mean(db):
    job_id = db.create_job(_request(), 1.0)["id"]
    assert db.get_job(job_id)["nraced"] == 0
    with pytest.raises(sqlite3.IntegrityError):
        db.add_iterations(job_id, [_item(1, raced=-1)])
    with pytest.raises(sqlite3.IntegrityError):
        db.update_job(job_id, nraced=-1)
    with pytest.raises(ValueError, match="raced: one flag per cost"):
        db.add_evaluations(job_id, 1, np.zeros((2, 25)), np.array([1.0, 2.0]), np.array([True]))
    # an iteration reported without the racing fields (a worker from before racing) was not raced
    db.add_iterations(job_id, [{k: v for k, v in _item(1).items() if k not in ("raced", "mean_is_bound")}])
    assert db.history(job_id) == [_item(1)]
