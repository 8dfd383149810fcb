"""The dashboard's web application (FastAPI): the page, its static files, a websocket of live
samples and state, and the JSON API of the table, the design, the flash and the pairing.

Who may do what (:class:`Access`):

* anyone who can reach the address may **watch**: the page, the websocket, ``GET /api/...``,
  the sensitivity curves and the predicted residual of a crane file they load (computed only);
* **write** (record to a file on the host, design, flash, pair) needs the session to be writable
  (``read_only`` False: the default only on a localhost bind) and every write request to carry
  the header ``X-Dashboard-Token`` with the session's token. A cross-site page cannot set that
  header (it would need a CORS preflight this server never grants), so a browser visiting some
  other site cannot flash the board through this one.

Example::

    app = create_app(session, Access(read_only=False, token="s3cret"))
    uvicorn.run(app, host="127.0.0.1", port=8021)
"""
from __future__ import annotations

import asyncio
import hmac
import math
import secrets
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Header, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from host import wire
from host.dashboard import model
from host.dashboard.session import BoardSession

__all__ = ["Access", "ServerThread", "create_app", "STATIC_DIR", "plotly_js_path"]

STATIC_DIR = Path(__file__).with_name("static")
#: The websocket pushes samples this often (s) and the state every this many pushes.
PUSH_PERIOD_S = 0.1
STATE_EVERY = 4
#: The largest crane file accepted from the page (bytes).
MAX_CRANE_BYTES = 256 * 1024


def plotly_js_path() -> Path:
    """plotly.js as the ``plotly`` Python package ships it (served from there: the page fetches
    nothing from the internet)."""
    import plotly

    return Path(plotly.__file__).parent / "package_data" / "plotly.min.js"


@dataclass
class Access:
    """Who may write: ``read_only`` refuses every write; else a write needs ``token`` in the
    ``X-Dashboard-Token`` header (compared in constant time)."""

    read_only: bool = True
    token: str = field(default_factory=lambda: secrets.token_urlsafe(18))

    def may_write(self, header_token: str | None) -> bool:
        """True when this request may record, design, flash or pair."""
        return (not self.read_only and header_token is not None
                and hmac.compare_digest(header_token.encode(), self.token.encode()))


def _finite(x: Any) -> Any:
    """JSON has no NaN: NaN and infinities become None, recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def create_app(session: BoardSession, access: Access, *, crane_dir: Path | None = None):
    """The FastAPI application serving ``session`` with ``access`` (see the module docstring).

    ``crane_dir`` is where crane files loaded from the page are kept (default: a new temporary
    folder). Routes: ``/`` (the page), ``/static/*``, ``/ws`` (live), ``GET /api/state``,
    ``GET /api/table``, ``POST /api/crane``, ``POST /api/residual``, ``POST /api/design``,
    ``POST /api/flash``, ``POST /api/pair``, ``POST /api/record``, ``GET /api/job/{id}``.
    """
    app = FastAPI(title="crane-shaper dashboard", docs_url=None, redoc_url=None, openapi_url=None)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    cranes = Path(crane_dir) if crane_dir is not None else Path(tempfile.mkdtemp(prefix="crane-dashboard-"))
    state: dict[str, Any] = {"crane": None, "crane_name": None, "designs": {}, "next_design": 1}
    tick_us = int(session.info["tick_us"])

    def need_write(token: str | None) -> None:
        if access.read_only:
            raise HTTPException(403, "read-only dashboard: watching only (no record, design, flash or pair)")
        if not access.may_write(token):
            raise HTTPException(403, "write access needs the session's token (X-Dashboard-Token)")

    def table_payload(image: bytes) -> dict[str, Any]:
        view = model.table_view(image, tick_us)
        bands = state["crane"]["bands_hz"] if state["crane"] else []
        f = model.frequency_grid_hz(bands)
        return {"view": view, "freq_hz": f.tolist(), "v": model.sensitivity_curves(view, f)}

    @app.get("/", response_class=HTMLResponse)
    def index() -> HTMLResponse:
        return HTMLResponse((STATIC_DIR / "index.html").read_text(encoding="utf-8"))

    @app.get("/vendor/plotly.min.js")
    def plotly_js() -> FileResponse:
        return FileResponse(plotly_js_path(), media_type="text/javascript")

    @app.get("/favicon.ico")
    def favicon() -> FileResponse:
        return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml")

    @app.get("/api/state")
    def api_state(x_dashboard_token: str | None = Header(default=None)) -> JSONResponse:
        snap = session.snapshot()
        snap.update(read_only=access.read_only, may_write=access.may_write(x_dashboard_token),
                    counters=list(_counter_rows(snap["status"])), crane=state["crane"],
                    states=[st["name"] for st in wire.SPEC["states"]], display_every=session.display_every)
        return JSONResponse(_finite(snap))

    @app.get("/api/table")
    def api_table() -> JSONResponse:
        return JSONResponse(_finite(table_payload(session.active_table) | {"crane": state["crane"]}))

    @app.post("/api/crane")
    async def api_crane(request: Request) -> JSONResponse:
        body = await request.body()
        if len(body) > MAX_CRANE_BYTES:
            raise HTTPException(413, f"a crane file is at most {MAX_CRANE_BYTES} bytes")
        name = "".join(c for c in request.query_params.get("name", "crane.toml") if c.isalnum() or c in "._-")[:80]
        path = cranes / f"{len(list(cranes.iterdir())) + 1}-{name or 'crane.toml'}"
        path.write_bytes(body)
        try:
            bands = await asyncio.to_thread(model.crane_mode_bands_hz, path)
        except (ValueError, KeyError, TypeError, OSError) as exc:
            raise HTTPException(400, f"crane file: {exc}") from None
        state["crane"] = bands | {"path": str(path), "name": name}
        return JSONResponse(_finite(state["crane"]))

    @app.post("/api/residual")
    async def api_residual(request: Request) -> JSONResponse:
        q = await request.json()
        if state["crane"] is None:
            raise HTTPException(400, "load a crane file first")
        try:
            view = model.table_view(session.active_table, tick_us)
            r = await asyncio.to_thread(model.predicted_residual, view, state["crane"]["path"],
                                        speed_fraction=float(q.get("speed_fraction", 1.0)),
                                        cruise_s=float(q.get("cruise_s", 0.25)), table=int(q.get("table", 0)))
        except ValueError as exc:
            raise HTTPException(400, str(exc)) from None
        return JSONResponse(_finite(r))

    @app.post("/api/design")
    async def api_design(request: Request, x_dashboard_token: str | None = Header(default=None)) -> JSONResponse:
        need_write(x_dashboard_token)
        q = await request.json()
        if state["crane"] is None:
            raise HTTPException(400, "load a crane file first")
        crane_path = state["crane"]["path"]
        from host.dashboard.actions import design_job

        run = design_job(crane_path, vtol=q.get("vtol"), qualify_ms=q.get("qualify_ms"),
                         on_design=lambda d: _keep_design(state, d), table_payload=table_payload)
        info, sequence = dict(session.info), session.next_sequence()
        job = session.submit_compute("design", lambda say: run(info, sequence, say))
        return JSONResponse({"job": job.id})

    @app.post("/api/flash")
    async def api_flash(request: Request, x_dashboard_token: str | None = Header(default=None)) -> JSONResponse:
        need_write(x_dashboard_token)
        q = await request.json()
        d = state["designs"].get(int(q.get("design", 0)))
        if d is None:
            raise HTTPException(400, "no such design: run the dry run first")
        from host.dashboard.actions import flash_job

        return JSONResponse({"job": session.submit("flash", flash_job(d)).id})

    @app.post("/api/pair")
    async def api_pair(request: Request, x_dashboard_token: str | None = Header(default=None)) -> JSONResponse:
        need_write(x_dashboard_token)
        q = await request.json()
        from host.dashboard.actions import pair_job

        try:
            fn = pair_job(str(q.get("action", "")), addr64=q.get("addr64"), teach_s=q.get("teach_s"))
        except ValueError as exc:
            raise HTTPException(400, str(exc)) from None
        return JSONResponse({"job": session.submit("pair", fn).id})

    @app.post("/api/record")
    async def api_record(request: Request, x_dashboard_token: str | None = Header(default=None)) -> JSONResponse:
        need_write(x_dashboard_token)
        q = await request.json()
        try:
            if q.get("action") == "start":
                session.start_recording(Path(str(q.get("path", ""))).expanduser())
                return JSONResponse({"recording": True})
            return JSONResponse(await asyncio.to_thread(session.stop_recording))
        except ValueError as exc:
            raise HTTPException(400, str(exc)) from None

    @app.get("/api/job/{job_id}")
    def api_job(job_id: int) -> JSONResponse:
        job = session.job(job_id)
        if job is None:
            raise HTTPException(404, "no such job")
        return JSONResponse(_finite(job.as_dict()))

    @app.websocket("/ws")
    async def ws(sock: WebSocket) -> None:
        await sock.accept()
        seq, n = 0, 0
        try:
            while True:
                seq, samples = session.samples_since(seq)
                msg: dict[str, Any] = {"samples": samples}
                if n % STATE_EVERY == 0:
                    snap = session.snapshot()
                    snap["counters"] = list(_counter_rows(snap["status"]))
                    msg["state"] = snap
                n += 1
                await sock.send_json(_finite(msg))
                await asyncio.sleep(PUSH_PERIOD_S)
        except (WebSocketDisconnect, RuntimeError):
            return

    return app


def _keep_design(state: dict[str, Any], d: Any) -> int:
    did = state["next_design"]
    state["next_design"] += 1
    state["designs"] = {did: d}          # only the last dry run can be flashed
    return did


def _counter_rows(status: dict[str, Any] | None):
    """Every wire.json counter with its STATUS value (None when STATUS does not carry it)."""
    from host import wire

    for c in wire.SPEC["counters"]:
        yield {"name": c["name"], "value": None if status is None else status.get(c["name"]), "doc": c["doc"]}


class ServerThread:
    """The application served by uvicorn in a background thread (tests, the screenshot tool).

    ``port`` 0 picks a free port; :attr:`url` is the page's address once :meth:`start` returns.
    Example::

        with ServerThread(create_app(session, Access(read_only=False))) as srv:
            print(srv.url)          # http://127.0.0.1:40123/
    """

    def __init__(self, app: Any, bind: str = "127.0.0.1", port: int = 0, *, start_timeout_s: float = 60.0) -> None:
        import uvicorn

        self._server = uvicorn.Server(uvicorn.Config(app, host=bind, port=port, log_level="warning"))
        self._server.install_signal_handlers = lambda: None   # type: ignore[method-assign]  # not the main thread
        self.bind = bind
        self.start_timeout_s = float(start_timeout_s)
        self.url = ""
        self._thread: Any = None

    def start(self) -> "ServerThread":
        """Start serving; returns once the socket listens (RuntimeError after ``start_timeout_s``)."""
        import threading
        import time

        self._thread = threading.Thread(target=self._server.run, name="dashboard-http", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + self.start_timeout_s
        while not self._server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError("the dashboard's HTTP server did not start")
            time.sleep(0.02)
        port = self._server.servers[0].sockets[0].getsockname()[1]
        self.url = f"http://{self.bind}:{port}/"
        return self

    def stop(self) -> None:
        """Stop serving and wait for the thread."""
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10)

    def __enter__(self) -> "ServerThread":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
