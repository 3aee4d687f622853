"""The Monte Carlo's error model and correction-burn policy (plans/montecarlo.py): one row per
setting (model/settings.py's Setting: its default, unit, bounds and `msfi simulate` flag), and the
``Errors`` the runs take. No numba here: the CLI reads the table before it chooses its kernels."""
from __future__ import annotations

import math
from dataclasses import dataclass

from msfi_core.model.settings import Setting

#: the error model and the policy: one row each (docs/spec/MODEL.md, Operations); `msfi simulate`
#: has a flag per row
ERRORS = (
    Setting("simulate", "magnitude_sigma", 0.01, "burn magnitude error, 1-sigma fraction", lo=0.0, hi=0.5,
            cli="--magnitude-sigma"),
    Setting("simulate", "pointing_sigma_deg", 1.0, "burn pointing error, 1-sigma", unit="deg", lo=0.0, hi=30.0,
            cli="--pointing-sigma"),
    Setting("simulate", "nav_pos_sigma_km", 0.1, "navigation position error at each re-target, 1-sigma per axis",
            unit="km", lo=0.0, hi=100.0, cli="--nav-pos-sigma"),
    Setting("simulate", "nav_vel_sigma_m_s", 0.1, "navigation velocity error at each re-target, 1-sigma per axis",
            unit="m/s", lo=0.0, hi=100.0, cli="--nav-vel-sigma"),
    Setting("simulate", "density_sigma", 0.2, "atmospheric density scale error per leg, 1-sigma fraction", lo=0.0,
            hi=0.9, cli="--density-sigma"),
    Setting("simulate", "tcm_lead_h", 0.0, "correction burns this long before each flyby (0: none; several: "
            "comma-separated, e.g. 2,0.3)", unit="h", lo=0.0, hi=48.0, cli="--tcm-lead"),
    Setting("simulate", "tcm_midcourse", False, "a correction burn midway between each leg's impulses", kind="bool",
            cli="--tcm-midcourse"),
    Setting("simulate", "tcm_deadband_sigma", 0.0, "a correction burn is not given when the flyby predicted from "
            "its estimate is within this many sigma of the aim point, sigma the navigation error carried to the "
            "flyby (root 3 x hypot(position sigma, velocity sigma x lead)); 0: every burn given", lo=0.0, hi=10.0,
            cli="--tcm-deadband"),
    Setting("simulate", "retarget", True, "each leg re-targeted from the navigated state before it (off: its "
            "planned impulses, open loop)", kind="bool", cli="--retarget"),
    Setting("simulate", "truth", "full", "the model the runs fly in: full (the full force model) or plan (the "
            "plan's own, the check that a run without errors is the plan)", kind="choice", choices=("full", "plan"),
            cli="--truth"),
)


_D = {r.key: r.default for r in ERRORS}


@dataclass(frozen=True)
class Errors:
    """The settings of one Monte Carlo (the rows of ERRORS, their defaults)."""
    magnitude_sigma: float = _D["magnitude_sigma"]
    pointing_sigma_deg: float = _D["pointing_sigma_deg"]
    nav_pos_sigma_km: float = _D["nav_pos_sigma_km"]
    nav_vel_sigma_m_s: float = _D["nav_vel_sigma_m_s"]
    density_sigma: float = _D["density_sigma"]
    tcm_lead_h: tuple = ()             # the leads (h) of the correction burns before each flyby
    tcm_midcourse: bool = _D["tcm_midcourse"]
    tcm_deadband_sigma: float = _D["tcm_deadband_sigma"]
    retarget: bool = _D["retarget"]
    truth: str = _D["truth"]

    @classmethod
    def of(cls, values: dict) -> "Errors":
        """From {key: value} in the rows' units, each checked against its row (ValueError names it)."""
        rows = {r.key: r for r in ERRORS}
        unknown = [k for k in values if k not in rows]
        if unknown:
            raise ValueError(f"unknown error setting(s) {', '.join(unknown)}; the settings are {', '.join(rows)}")
        out = {}
        for k, v in values.items():
            if v is None:
                continue
            if k == "tcm_lead_h":
                leads = [v] if isinstance(v, (int, float)) else list(v)
                out[k] = tuple(sorted({rows[k].check(x) for x in leads if x != 0}, reverse=True))
            else:
                out[k] = rows[k].check(v)
        return cls(**out)

    def carried_km(self, lead_s: float) -> float:
        """The navigation error (km, 1-sigma, all three axes) an estimate made lead_s before the flyby
        carries to it on a straight line: root 3 x hypot(position sigma, velocity sigma x lead)."""
        return math.sqrt(3.0) * math.hypot(self.nav_pos_sigma_km, self.nav_vel_sigma_m_s * 1e-3 * lead_s)

    def deadband_km(self, lead_s: float) -> float:
        """The correction burn's dead band (km) at lead_s before the flyby (tcm_deadband_sigma)."""
        return self.tcm_deadband_sigma * self.carried_km(lead_s)

    def __post_init__(self):
        lead = self.tcm_lead_h
        leads = () if lead in (None, 0, 0.0) else (lead,) if isinstance(lead, (int, float)) else tuple(lead)
        object.__setattr__(self, "tcm_lead_h", tuple(sorted((float(x) for x in leads if x), reverse=True)))


assert tuple(Errors.__dataclass_fields__) == tuple(_D), "one field per row of ERRORS"
