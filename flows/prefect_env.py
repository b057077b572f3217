"""Prefect environment defaults, applied before Prefect is imported.

With no ``PREFECT_API_URL`` Prefect starts a temporary local server on SQLite; we keep its home
(database, results) inside the project (``.prefect/``) unless ``PREFECT_HOME`` is set.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

__all__ = ["configure_prefect", "PROJECT_ROOT"]

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def configure_prefect(debug: bool = False) -> None:
    """Set project defaults for Prefect without overriding anything the user set."""
    os.environ.setdefault("PREFECT_HOME", str(PROJECT_ROOT / ".prefect"))
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")
    # Our command line prints one line per failure; Prefect's own tracebacks only with --debug.
    os.environ.setdefault("PREFECT_LOGGING_LEVEL", "INFO" if debug else "CRITICAL")
    os.environ.setdefault("PREFECT_LOGGING_LOG_PRINTS", "false")
    # The temporary server's own services log tracebacks while it is stopped mid-flush; not ours to show.
    os.environ.setdefault("PREFECT_SERVER_LOGGING_LEVEL", "INFO" if debug else "CRITICAL")
    if not debug:
        # Prefect's background services log under their class names (not "prefect.*"); at exit they
        # warn while flushing events to the temporary server, which is noise for a command line.
        for name in ("EventsWorker", "APILogWorker"):
            logging.getLogger(name).setLevel(logging.ERROR)
