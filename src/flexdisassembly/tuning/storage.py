"""Where a study lives (an SQLAlchemy URL) and the lock its workers share.

* Default: an SQLite file, ``OUT/study.db`` (embedded, no server). SQLite waits up to
  :data:`SQLITE_TIMEOUT_S` for a write lock held by another worker instead of failing
  with "database is locked".
* Any SQLAlchemy URL works: ``postgresql+psycopg2://user:pw@host:5432/db`` for workers on
  many machines (``mysql+pymysql://...`` too, with its driver installed).
* Heartbeats: every worker records one for its running trial every
  :data:`HEARTBEAT_S`; a trial whose heartbeat is older than :data:`GRACE_S` (its
  worker was killed, its machine lost) is failed by the next worker that claims a
  trial, and then retried (:mod:`flexdisassembly.tuning.study`).
* :func:`study_lock` serialises *claiming* a trial (deciding whether the study needs
  one more, and creating or popping it) across every worker of a study: a file lock
  beside an SQLite file, ``pg_advisory_lock`` on PostgreSQL, ``GET_LOCK`` on MySQL.
  That is what makes ``--trials N`` exact with any number of workers.
"""

from __future__ import annotations

import hashlib
import threading
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

SQLITE_TIMEOUT_S = 120
HEARTBEAT_S = 30
GRACE_S = 180
DB_FILE = "study.db"


def default_storage(out: str | Path) -> str:
    return sqlite_url(Path(out) / DB_FILE)


def sqlite_url(path: str | Path) -> str:
    return "sqlite:///" + str(Path(path).resolve())


def _url(url: str):
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        return make_url(url)
    except ArgumentError:
        raise ValueError(f"--storage: {url!r} is not an SQLAlchemy URL (e.g. sqlite:///study.db, "
                         "postgresql+psycopg2://user@host:5432/db)") from None


def sqlite_path(url: str) -> Path | None:
    """The database file of an SQLite URL (``None`` for other databases)."""
    u = _url(url)
    if u.get_backend_name() != "sqlite":
        return None
    if not u.database or u.database == ":memory:" or u.database.startswith("file::memory:"):
        raise ValueError(f"--storage: {url!r} is an in-memory SQLite database; a study needs a file "
                         "(sqlite:///path/study.db) so workers share it and a rerun resumes it")
    return Path(u.database)


def normalize(url: str) -> str:
    """``url`` with a relative SQLite path made absolute (workers may run elsewhere)."""
    path = sqlite_path(url)
    if path is not None and not path.is_absolute():
        return sqlite_url(path)
    return url


def describe(url: str) -> str:
    """The URL without its password (for logs)."""
    return _url(url).render_as_string(hide_password=True)


def make_storage(url: str):
    """An Optuna ``RDBStorage`` for ``url`` with heartbeats and the settings its database needs."""
    import optuna

    engine_kwargs: dict[str, Any] = {}
    path = sqlite_path(url)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        engine_kwargs["connect_args"] = {"timeout": SQLITE_TIMEOUT_S}
    else:
        engine_kwargs["pool_pre_ping"] = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        try:
            return optuna.storages.RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=HEARTBEAT_S,
                                              grace_period=GRACE_S)
        except ImportError as exc:  # optuna re-raises a missing driver as a plain ImportError
            raise ValueError(f"--storage: the driver of {describe(url)!r} is not installed ({str(exc).splitlines()[0]})") from None
        except Exception as exc:  # sqlalchemy: unknown dialect (ArgumentError), unreachable server (OperationalError)
            from sqlalchemy.exc import SQLAlchemyError

            if not isinstance(exc, SQLAlchemyError):
                raise
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ValueError(f"--storage: cannot open {describe(url)!r} ({type(exc).__name__}: {first})") from None


def _key(study: str) -> int:
    """A signed 64-bit key for an advisory lock, from the study name."""
    return int.from_bytes(hashlib.sha1(f"flexdis-tune:{study}".encode()).digest()[:8], "big", signed=True)


class StudyLock:
    """A re-acquirable, cross-process lock for one study (see the module doc)."""

    def __init__(self, url: str, study: str):
        self.url, self.study = url, study
        self._thread = threading.Lock()
        self._fh = None
        self._conn = None
        self._engine = None
        self.kind = "none"
        backend = _url(url).get_backend_name()
        if backend == "sqlite":
            self.kind = "file"
            self._path = sqlite_path(url).with_name(sqlite_path(url).name + ".lock")
        elif backend in ("postgresql", "mysql", "mariadb"):
            self.kind = backend

    def acquire(self) -> None:
        self._thread.acquire()
        try:
            if self.kind == "file":
                import fcntl

                self._path.parent.mkdir(parents=True, exist_ok=True)
                self._fh = open(self._path, "a+")
                fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX)
            elif self.kind in ("postgresql", "mysql", "mariadb"):
                from sqlalchemy import create_engine, text
                from sqlalchemy.pool import NullPool

                if self._engine is None:
                    self._engine = create_engine(self.url, poolclass=NullPool)
                self._conn = self._engine.connect()
                if self.kind == "postgresql":
                    self._conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": _key(self.study)})
                else:
                    self._conn.execute(text("SELECT GET_LOCK(:k, -1)"), {"k": f"flexdis-tune:{self.study}"[:64]})
                self._conn.commit()
        except BaseException:
            self._thread.release()
            raise

    def release(self) -> None:
        try:
            if self._fh is not None:
                import fcntl

                fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
                self._fh.close()
                self._fh = None
            if self._conn is not None:
                from sqlalchemy import text

                try:
                    if self.kind == "postgresql":
                        self._conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": _key(self.study)})
                    else:
                        self._conn.execute(text("SELECT RELEASE_LOCK(:k)"), {"k": f"flexdis-tune:{self.study}"[:64]})
                    self._conn.commit()
                finally:  # closing the session releases the lock anyway
                    self._conn.close()
                    self._conn = None
        finally:
            self._thread.release()

    @contextmanager
    def held(self) -> Iterator[None]:
        self.acquire()
        try:
            yield
        finally:
            self.release()

    def close(self) -> None:
        if self._engine is not None:
            self._engine.dispose()
            self._engine = None


def study_lock(url: str, study: str) -> StudyLock:
    lock = StudyLock(url, study)
    if lock.kind == "none":
        warnings.warn(f"--storage {describe(url)}: no cross-process lock for this database; with several workers "
                      "--trials may be exceeded by up to workers - 1", stacklevel=2)
    return lock
