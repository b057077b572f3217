"""Prefect flows and the ``aeroplace`` command line: wiring only."""
