"""The rocket equation, once: the propellant that impulses of total dv take from a servicer of
initial mass m0 with exhaust speed Isp x g0 (Tsiolkovsky). ``propellant_kg`` is called from Python
(on a number or a numpy array: the GA's objective, the plan, the correction, the verifier) and
``propellant_kg_jit`` is the same function compiled for the leg kernel (model/legs.py)."""
from __future__ import annotations

import numba as nb
import numpy as np

from msfi_core.jit import JIT


def propellant_kg(m0_kg, exhaust_m_s, dv_m_s):
    """Propellant [kg] of total impulse dv_m_s [m/s] (a number or an array)."""
    return m0_kg * (1.0 - np.exp(-dv_m_s / exhaust_m_s))


def exhaust_m_s(servicer) -> float:
    """A servicer's (model.scenario.ServicerSpec) exhaust speed Isp x g0 [m/s]."""
    return servicer.isp_s * servicer.g0_m_s2


propellant_kg_jit = nb.njit(**JIT)(propellant_kg)
