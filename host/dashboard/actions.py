"""The dashboard's writes as jobs of the device thread, built from the CLI's own library calls.

* :func:`design_job`: the dry run. The board's limits (:func:`host.design.limits_from_info`, or
  :func:`host.family.family_limits_from_info` for a crane with an envelope), then the design and
  its checks exactly as ``python -m host.design_and_flash --crane FILE --dry-run`` makes them
  (:func:`host.plan.checked_design` with the crane's actuator, :func:`host.plan.crane_actuator`;
  a family: :func:`host.family.design_crane_family` and :func:`host.family.check_family_fits`),
  its summary (:func:`host.design.summary`, :func:`host.family.family_summary`) and the new
  table beside the one in force.
* :func:`flash_job`: :func:`host.flash.flash_device` (write, read back, commit, confirm), its
  progress lines, and the board's STATUS afterwards.
* :func:`pair_job`: PAIR_SET / PAIR_CLEAR / a teach-in (:func:`host.pair.parse_addr64`,
  :func:`host.pair.teach`, :func:`host.pair.describe`).

Each returns ``fn(dev, say) -> dict`` for :meth:`host.dashboard.session.BoardSession.submit`;
``say`` receives the log lines the page shows.

Example::

    job = session.submit("design", design_job("my_crane.toml", on_design=keep, table_payload=show))
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from host.design import DEFAULT_INSENSITIVITY, DEFAULT_LINK_TIMEOUT_MS, DEFAULT_QUALIFY_MS, DEFAULT_VTOL, design_spec, limits_from_info, summary
from host.device import Device

__all__ = ["design_job", "flash_job", "pair_job"]

Say = Callable[[str], None]


def design_job(crane: str | Path, *, vtol: float | None = None, qualify_ms: float | str | None = None,
               on_design: Callable[[Any], int], table_payload: Callable[[bytes], dict[str, Any]]
               ) -> Callable[[dict[str, Any], int, Say], dict[str, Any]]:
    """The dry run for the crane file ``crane`` on the board whose INFO is given.

    It needs no request to the board (the board's INFO and its active sequence are passed in),
    so it runs beside the device thread (:meth:`~host.dashboard.session.BoardSession.submit_compute`):
    telemetry is read and recorded while it designs, for as long as a family takes.

    Parameters
    ----------
    crane : str or Path
        The crane file (TOML) or preset name.
    vtol : float, optional
        Tolerated residual vibration, fraction (default :data:`host.design.DEFAULT_VTOL`).
    qualify_ms : float or "shaper", optional
        The qualify time, ms (default :data:`host.design.DEFAULT_QUALIFY_MS`).
    on_design : callable
        Keeps the design for a later flash; returns its id.
    table_payload : callable
        The page's view of a table image (``server.table_payload``).

    Returns
    -------
    callable
        ``fn(info, sequence, say)`` (the board's INFO reply, the sequence a flash would write)
        returning ``{"design": id, "summary", "new": payload, "size_bytes"}``.
    """
    vtol = DEFAULT_VTOL if vtol is None else float(vtol)
    qualify = DEFAULT_QUALIFY_MS if qualify_ms in (None, "") else qualify_ms
    if not isinstance(qualify, str):
        qualify = float(qualify)

    def run(info: dict[str, Any], sequence: int, say: Say) -> dict[str, Any]:
        from host.design import resolve_crane

        crane_obj, name = resolve_crane(crane)
        say(f"designing for {name} on the board's limits (tick {info['tick_us']} us, "
            f"{info['max_taps']} taps, ring {info['ring_ticks']} ticks)")
        if getattr(crane_obj, "envelope", None) is not None:
            from host.family import (DEFAULT_ENVELOPE_AMPLITUDE_DEG, check_family_fits, design_crane_family,
                                     family_limits_from_info, family_summary)

            lim = family_limits_from_info(info)
            d = design_crane_family(crane_obj, tick_us=lim["tick_us"], max_taps=lim["max_taps"],
                                    ring_ticks=lim["ring_ticks"], max_tables=lim["max_tables"], vtol=vtol,
                                    insensitivity=DEFAULT_INSENSITIVITY,
                                    max_amplitude_deg=DEFAULT_ENVELOPE_AMPLITUDE_DEG, qualify_ms=qualify,
                                    link_timeout_ms=DEFAULT_LINK_TIMEOUT_MS)
            check_family_fits(d, lim)
            text = family_summary(d)
        else:
            from host.plan import checked_design, crane_actuator

            spec = design_spec(crane=crane, vtol=vtol)
            d = checked_design(spec, limits_from_info(info), vtol=vtol, qualify_ms=qualify,
                               actuator=crane_actuator(crane), note=say)
            text = summary(d)
        for line in text.splitlines():
            say(line)
        image = d.encode(sequence=sequence)
        did = on_design(d)
        say(f"dry run done: {len(image)} bytes; nothing was written (design {did})")
        return {"design": did, "summary": text, "new": table_payload(image), "size_bytes": len(image)}

    return run


def flash_job(d: Any, *, confirm_timeout_s: float = 5.0) -> Callable[[Device, Say], dict[str, Any]]:
    """Write, read back, commit and confirm the design ``d`` (:func:`host.flash.flash_device`).

    Returns ``fn(dev, say)`` returning ``{"sequence", "status"}`` (the board's STATUS after the
    table became active).
    """
    def run(dev: Device, say: Say) -> dict[str, Any]:
        from host.dashboard.session import _LineStream
        from host.flash import flash_device

        stream = _LineStream(say)
        seq = flash_device(dev, d, confirm_timeout_s=confirm_timeout_s, out=stream, err=stream)
        st = dev.status()
        say(f"the board answers: active sequence {st['active_sequence']} in slot {st['active_slot']}, "
            f"pending {st['pending']}")
        return {"sequence": int(seq), "status": {k: v for k, v in st.items() if k != "status"}}

    return run


def pair_job(action: str, *, addr64: str | None = None, teach_s: int | None = None
             ) -> Callable[[Device, Say], dict[str, Any]]:
    """Pair the board: ``action`` "set" (``addr64`` hex, SH:SL), "clear" or "teach" (``teach_s``
    s, 1 .. wire.json radio.teach_max_s). ValueError at once for a bad address or time.

    Returns ``fn(dev, say)`` returning ``{"pairing": one line (host.pair.describe)}``.
    """
    from host import wire
    from host.pair import describe, parse_addr64, teach

    if action == "set":
        addr = parse_addr64(str(addr64 or ""))
    elif action == "teach":
        tmax = int(wire.SPEC["radio"]["teach_max_s"])
        try:
            t = int(teach_s)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise ValueError(f"teach-in: seconds 1..{tmax}, got {teach_s!r}") from None
        if not 1 <= t <= tmax:
            raise ValueError(f"teach-in: seconds 1..{tmax}, got {t}")
    elif action != "clear":
        raise ValueError(f"pair action must be set, clear or teach, got {action!r}")

    def run(dev: Device, say: Say) -> dict[str, Any]:
        if action == "set":
            dev.pair_set(addr)
        elif action == "clear":
            dev.pair_clear()
        else:
            say(f"teach-in for {t} s: switch the remote on")
            if teach(dev, t) is None:
                raise ValueError(f"no remote heard within {t} s (the pairing in force stays)")
        line = describe(dev.pair_get())
        say(line)
        return {"pairing": line}

    return run
