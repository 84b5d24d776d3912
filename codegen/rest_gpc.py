"""The GPC's rest gains (``controller.gpc.rest_observer_poles``; docs/firmware.md "The rest gains"),
as :class:`codegen.spec.ControllerSpec` holds them (its field ``rest``, a :class:`RestGpc`).

At rest (a constant preview and ``plaus_rest_n`` GPC updates in a row that moved the encoder by less
than half a count) the C runs the same GPC with another observer polynomial ``T_rest``: the gains of
the filtered increments ``c_dy`` and of the filtered past moves ``r`` of the design with
``T_rest``, on the same payload models (synthesis/pipeline.py, ``Synthesis.gpc_rest``). The preview
gains do not depend on T (``K`` is the first row of ``(G'G + lambda I)^-1 G'``), and under a constant
preview only their sum ``ke_sum`` acts, so the rest mode keeps ``gpc_ke``. The GPC is incremental
(``dp_ref += ddp``), so the switch is bumpless in ``dp_ref``; the filtered histories ``dtheta``,
``ddp`` of one polynomial mean nothing to the other, so each switch clears them (the past taken at
rest: the encoder has been quiet for ``plaus_rest_n`` updates on entry, and the preview has just
changed at its far end on exit).

rest_t:
    ``T_rest(z^-1) = 1 + rest_t[0] z^-1 + ...`` (dimensionless, ascending), padded with zeros to the
    length of ``gpc_t`` (both are padded to the longer of the two).
rest_enter:
    GPC updates in a row within half an encoder count, under a constant preview, before the rest
    gains take over: ``controller.gpc.rest_quiet_s / sample_time_s`` rounded, at least 1 (``gpc_quiet``
    counts them, capped at the larger of this and ``plaus_rest_n``). Measured (docs/design-notes.md,
    section 9, rung 23): 4 updates (the rest-step split's 20 ms) enter the rest gains at the first
    turning point after an edge and leave a slow swing of several counts; 12-24 updates do not.
rest_c_tab, rest_r_tab:
    One row of ``c_dy`` [ref unit / load unit] and ``r`` (dimensionless) of the rest design per design
    payload, padded to the lengths of ``gpc_c_tab``, ``gpc_r_tab``; NAME_set_payload interpolates them
    as it does those. Empty: no rest gains (the C has no rest mode).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pneucascade.config import Config
from pneucascade.errors import ConfigError


@dataclass(frozen=True)
class RestGpc:
    rest_t: tuple[float, ...] = ()
    rest_c_tab: tuple[tuple[float, ...], ...] = ()
    rest_r_tab: tuple[tuple[float, ...], ...] = ()
    rest_enter: int = 0


def _pad(v: Any, n: int) -> tuple[float, ...]:
    v = [float(x) for x in np.asarray(v, dtype=float).ravel()]
    return tuple(v) + (0.0,) * (n - len(v))


def gpc_sizes(designs: tuple[Any, ...], rests: tuple[Any, ...]) -> tuple[int, int, int]:
    """(n_c, n_r, n_t): the common lengths of the c_dy, r and T (without its leading 1) rows of the
    payload designs and of the rest designs."""
    every = designs + rests
    return (max(len(d.c_dy) for d in every), max(len(d.r) for d in every),
            max(len(d.t_filter) - 1 for d in every))


def rest_gpc(cfg: Config, rests: tuple[Any, ...], n_c: int, n_r: int, n_t: int) -> RestGpc:
    """The rest gains of ``Synthesis.gpc_rest`` (one ``GpcDesign`` per design payload; () off),
    padded to the common lengths of :func:`gpc_sizes`.

    Raises
    ------
    ConfigError
        Rest gains without an encoder count (``sensors.encoder_resolution = 0``): the rest
        detector counts in encoder counts."""
    if not rests:
        return RestGpc()
    if not cfg.sensors.encoder_resolution > 0.0:
        raise ConfigError(f"{cfg.name} [controller.gpc]", "controller.gpc.rest_observer_poles",
                          "needs sensors.encoder_resolution > 0 (the rest detector counts encoder counts); "
                          "set it, or leave rest_observer_poles empty")
    g = cfg.controller
    return RestGpc(rest_t=_pad(rests[0].t_filter[1:], n_t), rest_c_tab=tuple(_pad(d.c_dy, n_c) for d in rests),
                   rest_r_tab=tuple(_pad(d.r, n_r) for d in rests),
                   rest_enter=max(1, round(g.gpc.rest_quiet_s / g.sample_time_s)))


def rest_json(rest: RestGpc) -> dict[str, Any]:
    """The rest gains, for manifest.json."""
    if not rest.rest_c_tab:
        return {}
    return {"rest": {"t": list(rest.rest_t), "c_dy": [list(r) for r in rest.rest_c_tab],
                     "r": [list(r) for r in rest.rest_r_tab], "enter_updates": rest.rest_enter,
                     "use": "under a constant preview after enter_updates quiet GPC updates, until the preview changes: "
                            "c_dy, r and t in place of the payload's; dtheta and ddp cleared at each switch"}}
