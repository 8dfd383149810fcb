"""The commissioning dashboard: a local web page of one board (docs/dashboard.md).

Parts, one room each:

* :mod:`host.dashboard.session`: the one thread that owns the board's :class:`host.device.Device`
  (telemetry, STATUS, pairing, jobs) and the recorder (CSV or Parquet, every sample);
* :mod:`host.dashboard.model`: what is shown of a table, computed with the project's library
  (table fields, sensitivity curves, the crane file's mode bands, the predicted residual);
* :mod:`host.dashboard.actions`: design (dry run), flash and pairing as jobs, with the same
  library calls as ``host.design_and_flash`` and ``host.pair``;
* :mod:`host.dashboard.server`: the FastAPI application (page, websocket, JSON API, access);
* :mod:`host.dashboard.screenshot`: the docs figure, taken in Chromium during a move;
* :mod:`host.dashboard.cli`: the command line (``python -m host.dashboard``, ``crane-dashboard``).
"""
