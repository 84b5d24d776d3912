"""The GPC's rest gains in the Python reference (:class:`codegen.reference.ReferenceController`
mixes :class:`RestGains` in): NAME_gpc_rest_switch, NAME_gpc_skip, the anchor of a long gap (which leaves the rest gains) and
the rest-mode choice of NAME_step, in the same order as the C (codegen/rest_gpc.py; docs/firmware.md "The rest gains")."""

from __future__ import annotations

from typing import Any

from .spec import GPC_INTERP_MAX


def rest_tabs(spec: Any) -> tuple:
    """The rest table NAME_set_payload interpolates after the payload's, one row per design payload:
    c_dy, then r, as NAME_gpc_rest_tab (none without rest gains)."""
    rest = spec.rest
    return (tuple(c + r for c, r in zip(rest.rest_c_tab, rest.rest_r_tab)),) if rest.rest_c_tab else ()


class RestGains:
    """NAME_t.gpc_rest and the switch; ``self.rest_gains`` holds the interpolated rest row,
    ``[c_dy + r]`` (NAME_t.gpc_cr[1], set by ``set_payload``), ``self.gpc_rest`` the mode."""

    spec: Any
    gpc_rest: int
    rest_gains: list
    dtheta: list
    ddp: list
    gpc_quiet: int
    gpc_skipped: int
    saturation: int

    @property
    def _quiet_cap(self) -> int:
        """REST_CAP: gpc_quiet counts up to the larger of REST_N and REST_ENTER."""
        p = self.spec.plausibility
        return max(p.plaus_rest_n, self.spec.rest.rest_enter) if self.spec.rest.rest_c_tab else p.plaus_rest_n

    def _rest_switch(self) -> None:
        """NAME_gpc_rest_switch: the other gain set; the filtered histories cleared."""
        self.gpc_rest ^= 1
        self.dtheta = [0.0] * len(self.dtheta)
        self.ddp = [0.0] * len(self.ddp)

    def _gpc_skip(self) -> None:
        """NAME_gpc_skip: one more skipped GPC sample (capped at GPC_INTERP_MAX + 1). A long gap
        leaves the rest gains at its anchor (:meth:`_leave_rest_at_anchor`), not here: a rejected
        call or a reference fault leaves the GPC state as it was."""
        self.gpc_skipped = GPC_INTERP_MAX + 1 if self.gpc_skipped >= GPC_INTERP_MAX else self.gpc_skipped + 1

    def _leave_rest_at_anchor(self) -> None:
        """NAME_gpc_resync's anchor after a long gap: a long gap is no rest, its fill runs on the
        payload's gains (a short gap's resync filters with the active polynomial, :meth:`_active_t`)."""
        if self.spec.rest.rest_c_tab and self.gpc_rest:
            self._rest_switch()

    def _active_t(self) -> Any:
        """NAME_gpc_tt[gpc_rest]: the observer polynomial (without its leading 1) of the active gains."""
        return self.spec.rest.rest_t if self.spec.rest.rest_c_tab and self.gpc_rest else self.spec.gpc_t

    def _rest_gains(self, refs: Any) -> tuple[Any, Any, Any]:
        """The rest-mode choice of a GPC update (on after REST_ENTER quiet updates under a constant
        preview with no valve saturation in the GPC period, off when the preview changes or the valve
        saturates), then the (t, c_dy, r) it runs."""
        sp = self.spec
        if not sp.rest.rest_c_tab:
            return sp.gpc_t, self.gpc_c, self.gpc_r
        flat, sat = refs[0] == refs[-1], self.saturation != 0   # the valve saturated in this GPC period
        if (not flat or sat) if self.gpc_rest else (self.gpc_quiet >= sp.rest.rest_enter and not sat and flat):
            self._rest_switch()
        if self.gpc_rest:
            n_c = len(sp.gpc_c_dy)
            return sp.rest.rest_t, self.rest_gains[0][:n_c], self.rest_gains[0][n_c:]
        return sp.gpc_t, self.gpc_c, self.gpc_r
