"""Mission time: seconds since the mission epoch t0 (continuous SI seconds, i.e. TT/TAI seconds),
with the conversions to UTC and TT Julian dates that SGP4 (UTC) and the precession-nutation and
sun models (TT) need. Leap seconds come from ERFA's table, so a mission that spans one is right.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import erfa
import numpy as np

_ISO = re.compile(r"^(\d{4})-(\d{2})-(\d{2})[T ](\d{2}):(\d{2}):(\d{2}(?:\.\d+)?)(Z|[+-]00:?00)?$")
DAY = 86400.0


def parse_utc(text: str) -> tuple[float, float]:
    """ISO 8601 UTC text ('2021-07-31T20:00:00Z') to a two-part UTC Julian date (ERFA quasi-JD)."""
    m = _ISO.match(text.strip()) if isinstance(text, str) and len(text) < 64 else None
    if not m:
        shown = repr(text) if len(repr(text)) <= 64 else repr(text)[:64] + "..."
        raise ValueError(f"{shown} is not an ISO 8601 UTC time such as 2021-07-31T20:00:00Z")
    y, mo, d, h, mi = (int(m.group(k)) for k in range(1, 6))
    s = float(m.group(6))
    try:
        with np.errstate(all="ignore"):
            u1, u2 = erfa.dtf2d("UTC", y, mo, d, h, mi, s)
    except (erfa.ErfaError, ValueError) as exc:
        raise ValueError(f"{text.strip()!r} is not a valid UTC time ({exc})") from None
    return float(u1), float(u2)


@dataclass(frozen=True)
class MissionClock:
    """Converts mission seconds t (since the epoch) to Julian dates and back."""

    epoch_utc: str
    tt1: float
    tt2: float

    @classmethod
    def from_iso(cls, epoch_utc: str) -> "MissionClock":
        u1, u2 = parse_utc(epoch_utc)
        tt1, tt2 = erfa.taitt(*erfa.utctai(u1, u2))
        return cls(epoch_utc, float(tt1), float(tt2))

    @classmethod
    def from_utc_jd(cls, u1: float, u2: float) -> "MissionClock":
        """A clock whose epoch is the two-part UTC Julian date u1 + u2 (e.g. a TLE epoch)."""
        tt1, tt2 = erfa.taitt(*erfa.utctai(u1, u2))
        iy, im, iday, ihmsf = erfa.d2dtf("UTC", 6, u1, u2)
        hh, mm, ss, us = (int(ihmsf[k]) for k in ("h", "m", "s", "f"))
        return cls(f"{int(iy):04d}-{int(im):02d}-{int(iday):02d}T{hh:02d}:{mm:02d}:{ss:02d}.{us:06d}Z",
                   float(tt1), float(tt2))

    def tt(self, t):
        """Two-part TT Julian date of mission seconds t (arrays)."""
        t = np.asarray(t, dtype=float)
        return np.full(t.shape, self.tt1), self.tt2 + t / DAY

    def utc(self, t):
        """Two-part UTC Julian date (ERFA quasi-JD, as SGP4 takes it) of mission seconds t."""
        tt1, tt2 = self.tt(t)
        return erfa.taiutc(*erfa.tttai(tt1, tt2))

    def iso(self, t, digits: int = 3) -> str:
        """ISO 8601 UTC text of one mission time t, to `digits` decimals of the second (3: ms)."""
        return self.isos([float(t)], digits)[0]

    def isos(self, t, digits: int = 3) -> list[str]:
        """iso() of many mission times at once (one ERFA call)."""
        u1, u2 = self.utc(np.asarray(t, dtype=float).reshape(-1))
        iy, im, iday, ihmsf = erfa.d2dtf("UTC", digits, u1, u2)
        return [f"{y:04d}-{m:02d}-{d:02d}T{hh:02d}:{mm:02d}:{ss:02d}.{f:0{digits}d}Z"
                for y, m, d, hh, mm, ss, f in zip(iy.tolist(), im.tolist(), iday.tolist(), ihmsf["h"].tolist(),
                                                  ihmsf["m"].tolist(), ihmsf["s"].tolist(), ihmsf["f"].tolist())]

    def seconds_of_utc(self, u1, u2):
        """Mission seconds of a two-part UTC Julian date."""
        tt1, tt2 = erfa.taitt(*erfa.utctai(u1, u2))
        return ((tt1 - self.tt1) + (tt2 - self.tt2)) * DAY

    def seconds_of_iso(self, text: str) -> float:
        return float(self.seconds_of_utc(*parse_utc(text)))
