"""Optuna storage URLs: where a study lives, its password kept out of every file, message and attribute.

``--storage`` is an SQLAlchemy URL (``sqlite:///...``, ``postgresql://...``); without it, SQLite in the log
folder. A password can be left out of the URL and given in ``SB3_MAXENT_STORAGE_PASSWORD``.
"""

from __future__ import annotations

import os
from pathlib import Path

PASSWORD_ENV = "SB3_MAXENT_STORAGE_PASSWORD"  # noqa: S105 (the name of the variable, not a password)


class StorageUnreachableError(RuntimeError):
    """The optuna storage cannot be connected to (the message carries the redacted URL and the reason)."""


def check_reachable(url: str, timeout: int = 10) -> None:
    """Connect once to a database storage, so that an unreachable server is one line, not a traceback after
    retries. SQLite files are created on demand and need no check.

    :raises StorageUnreachableError: with the URL's password replaced by ``***``
    """
    if url.startswith("sqlite"):
        return
    from sqlalchemy import create_engine, exc
    from sqlalchemy.engine import make_url

    password = make_url(url).password
    connect_args = {"connect_timeout": timeout} if url.startswith("postgresql") else {}
    engine = create_engine(url, connect_args=connect_args)
    try:
        with engine.connect():
            pass
    except exc.SQLAlchemyError as error:
        lines = str(getattr(error, "orig", None) or error).strip().splitlines() or [type(error).__name__]
        reason = " ".join(lines[0].split())
        if password:
            reason = reason.replace(str(password), "***")
        raise StorageUnreachableError(f"cannot connect to the storage {redact(url)}: {reason}") from None
    finally:
        engine.dispose()


def redact(url: str) -> str:
    """The URL with its password replaced by ``***`` (for messages, files and the study's attributes)."""
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not an SQLAlchemy URL: print nothing of it that could be secret
        return "<storage>"


def storage_url(storage: str | None, log_folder: str, algo: str) -> str:
    """The storage URL to connect to: ``--storage`` (with the password from the environment when the URL
    has none), else SQLite in the log folder."""
    if storage is None:
        path = Path(log_folder, algo, "optuna.db").resolve()
        path.parent.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{path}"
    from sqlalchemy.engine import make_url

    url = make_url(storage)
    if url.password is None and os.environ.get(PASSWORD_ENV):
        url = url.set(password=os.environ[PASSWORD_ENV])
    return url.render_as_string(hide_password=False)
