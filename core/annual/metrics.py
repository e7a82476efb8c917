"""Annual daylight metrics, accumulated over blocks of hours, per randomisation.

Every metric is computed from the hourly illuminance averaged over the R randomisations of
the coefficients, with the jackknife's standard error: √((R − 1)/R · Σ (θ₋ᵣ − mean θ₋)²)
over the R averages that leave one randomisation out (θ₋ᵣ). A metric with thresholds (DA,
sDA, UDI, EN 17037) computed from one randomisation's noisier hours is biased (noise moves
hours across a threshold, and points across sDA's 50 %), and the spread of such biased
values is no error bar of the mean: from the mean of all R that bias is about R times
smaller. The jackknife's bias correction is not applied: on step-like statistics (sDA is a
share of points) it amplifies the leave-one-out values' discreteness (tests/core/annual/
test_metrics.py). For the linear metrics (the mean illuminance) value and error equal the
plain mean ± s/√R over the randomisations. The direct sun is exact (no randomisation),
so ASE and the blinds schedule are the same in every randomisation.

Definitions (sources in docs/annual.md):
- DA(τ) (Reinhart & Walkenhorst 2001): per point, the share of occupied hours with E ≥ τ.
- cDA(τ) (Rogers 2006): per point, the mean over occupied hours of min(E / τ, 1).
- sDA(τ, f) (IES LM-83-12): the share of points whose DA(τ) ≥ f, with operable shading
  (blinds) as LM-83 schedules it: in each hour, when more than 2 % of the points receive
  more than 1000 lx of DIRECT sun with the shading open, the shading state is used for
  that hour (one shade group: all shaded glazing together).
- ASE(1000, 250) (LM-83-12): the share of points that receive more than 1000 lx of direct
  sun (shading open, sun only, no sky, no inter-reflection) in more than 250 occupied
  hours. Both comparisons strict, as LM-83's "exceeds … more than" (Ladybug's
  ``>= 250`` differs: `ase_hours_inclusive`).
- UDI (Nabil & Mardaljevic 2005; the 100-300-3000 split of Mardaljevic et al. 2012):
  per point, the shares of occupied hours with E < 100 (fell short), 100 ≤ E < 300
  (supplementary), 300 ≤ E ≤ 3000 (autonomous), E > 3000 (exceeded); thresholds
  configurable.
- EN 17037:2018+A1:2021 daylight provision, illuminance method: over the daylight hours
  (the half of the year's hours, 4380, with the largest diffuse horizontal illuminance),
  the target E_T over 50 % of the reference plane and the minimum target E_TM over 95 %,
  each for at least half the daylight hours; levels minimum 300/100, medium 500/300, high
  750/500 lx. Two evaluation orders that tools use: "per hour first" (each hour passes
  when ≥ 50 % / 95 % of the points reach E_T / E_TM; the criterion holds when ≥ 50 % of
  the daylight hours pass: ClimateStudio) and "per point first" (each point passes when it
  reaches E_T / E_TM in ≥ 50 % of the daylight hours; the criterion holds when ≥ 50 % /
  95 % of the points pass: Honeybee's en17037.py). No shading (the standard's case).
- LEED v4 EQ Daylight option 1: 2 points at sDA300/50% ≥ 55 %, 3 at ≥ 75 %, each only with
  ASE1000,250 ≤ 10 %; LEED v4.1: 1 / 2 / 3 points at sDA ≥ 40 / 55 / 75 % (ASE reported).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

#: EN 17037 levels: (name, target E_T, minimum target E_TM) lx
EN17037_LEVELS = (("minimum", 300.0, 100.0), ("medium", 500.0, 300.0), ("high", 750.0, 500.0))
#: the share of the year's hours that are EN 17037's daylight hours
EN17037_DAYLIGHT_HOURS = 4380


@dataclass
class MetricSettings:
    """Thresholds of the annual metrics (lx, shares in 0…1, hours)."""

    da_lx: float = 300.0
    sda_share: float = 0.5
    ase_lx: float = 1000.0
    ase_hours: float = 250.0
    ase_hours_inclusive: bool = False
    blinds_sun_lx: float = 1000.0
    blinds_point_share: float = 0.02
    udi_lx: tuple = (100.0, 300.0, 3000.0)
    extra_da_lx: tuple = ()
    en17037: bool = True

    def __post_init__(self):
        u = tuple(float(x) for x in self.udi_lx)
        if (
            len(u) < 1
            or any(not math.isfinite(x) or x <= 0 for x in u)
            or list(u) != sorted(set(u))
        ):
            raise ValueError(
                f"UDI thresholds must be increasing positive lx values, got {self.udi_lx!r}"
            )
        self.udi_lx = u
        for k in ("da_lx", "ase_lx", "blinds_sun_lx"):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{k} must be a positive number of lx, got {v!r}")
        for k in ("sda_share", "blinds_point_share"):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{k} must be a share in [0, 1], got {v!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def en17037_daylight_hours(diffuse_horizontal_lx) -> np.ndarray:
    """(8760,) bool: the 4380 hours of largest diffuse horizontal illuminance (ties by
    order of the hours), EN 17037's daylight hours."""
    e = np.asarray(diffuse_horizontal_lx, dtype=np.float64)
    order = np.argsort(-e, kind="stable")
    out = np.zeros(len(e), bool)
    out[order[:EN17037_DAYLIGHT_HOURS]] = True
    return out


def blinds_closed(direct_sun_lx, settings: MetricSettings) -> np.ndarray:
    """(h,) bool: hours in which LM-83 closes the shading: more than
    `blinds_point_share` of the points receive more than `blinds_sun_lx` of direct sun
    with the shading open; direct_sun_lx (S, h)."""
    share = np.mean(np.asarray(direct_sun_lx) > settings.blinds_sun_lx, axis=0)
    return share > settings.blinds_point_share


class _Counts:
    """Hours of E (R, S', h) at or above (`ge`), above (`gt`) a threshold, (R, S') int64;
    each threshold counted once."""

    def __init__(self, E):
        self.E, self._ge, self._gt = E, {}, {}

    def ge(self, t):
        if t not in self._ge:
            self._ge[t] = np.sum(self.E >= t, axis=2)
        return self._ge[t]

    def gt(self, t):
        if t not in self._gt:
            self._gt[t] = np.sum(self.E > t, axis=2)
        return self._gt[t]


def replicates(x: np.ndarray) -> np.ndarray:
    """The jackknife's replicates of R randomisations (R, ...): their mean and the R means
    that leave one out, (R + 1, ...); one randomisation stays as it is, (1, ...)."""
    R = x.shape[0]
    if R < 2:
        return x
    m = x.mean(axis=0)
    return np.concatenate([m[None], (R * m[None] - x) / (R - 1)]).astype(x.dtype, copy=False)


def jackknife(theta) -> tuple[np.ndarray, np.ndarray]:
    """A statistic of the replicates (R + 1, ...) → its value (of the mean, row 0) and the
    jackknife's standard error (module docstring); NaN error from one randomisation."""
    t = np.asarray(theta, dtype=np.float64)
    if t.shape[0] < 3:
        return t[0], np.full_like(t[0], np.nan)
    R = t.shape[0] - 1
    loo = t[1:]
    se = np.sqrt((R - 1) / R * np.sum((loo - loo.mean(axis=0)) ** 2, axis=0))
    return t[0], se


@dataclass
class Tally:
    """Sums over hours per jackknife replicate of the R randomisations (`replicates`: row 0
    their mean, row 1 + r the mean without randomisation r), filled block by block (`add`)."""

    R: int
    S: int
    settings: MetricSettings
    occupied_hours: int = 0
    daylight_hours: int = 0
    closed_hours: int = 0
    da: np.ndarray = None
    extra_da: np.ndarray = None
    cda: np.ndarray = None
    udi: np.ndarray = None
    mean: np.ndarray = None
    ase: np.ndarray = None
    en_point: np.ndarray = None
    en_hour: np.ndarray = None
    hours: int = 8760

    def __post_init__(self):
        S, st = self.S, self.settings
        R = self.R + 1 if self.R >= 2 else self.R  # the replicates' rows
        self.da = np.zeros((R, S))
        self.extra_da = np.zeros((len(st.extra_da_lx), R, S))
        self.cda = np.zeros((R, S))
        self.udi = np.zeros((len(st.udi_lx) + 1, R, S))
        self.mean = np.zeros((R, S))
        self.ase = np.zeros(S)
        self.en_point = np.zeros((len(EN17037_LEVELS), 2, R, S))
        #: per level, target, randomisation and hour: the points reaching it (summed over chunks)
        self.en_hour = np.zeros((len(EN17037_LEVELS), 2, R, self.hours), np.float32)
        self._occupied = np.zeros(self.hours, bool)
        self._daylight = np.zeros(self.hours, bool)
        self._closed = np.zeros(self.hours, bool)

    def add(
        self, shaded_lx, open_lx, direct_sun_lx, occupied, daylight, closed, hours=None, points=None
    ):
        """One block: illuminance with the LM-83 shading schedule (R, S', h), with the
        shading open (R, S', h), the open state's direct sun (S', h); occupied, daylight
        (EN 17037) and blinds-closed hours (h,) bool; `hours` (h,) their indices in the year
        (default 0…h−1), `points` the slice of the S points these S' are (default all).
        Blocks of one chunk of points over all hours, then the next chunk, sum exactly."""
        st = self.settings
        pts = slice(None) if points is None else points
        h_idx = np.arange(shaded_lx.shape[2]) if hours is None else np.asarray(hours)
        same = shaded_lx is open_lx  # no hour of the block shaded
        shaded_lx = replicates(shaded_lx)
        open_lx = shaded_lx if same else replicates(open_lx)
        self._occupied[h_idx] = occupied
        self._daylight[h_idx] = daylight
        self._closed[h_idx] = closed
        self.occupied_hours = int(self._occupied.sum())
        self.daylight_hours = int(self._daylight.sum())
        self.closed_hours = int(np.sum(self._occupied & self._closed))
        occ = np.flatnonzero(occupied)
        if len(occ):
            E = shaded_lx[:, :, occ]
            n = len(occ)
            count = _Counts(E)
            self.da[:, pts] += count.ge(st.da_lx)
            for k, t in enumerate(st.extra_da_lx):
                self.extra_da[k][:, pts] += count.ge(t)
            self.cda[:, pts] += np.sum(np.minimum(E / st.da_lx, 1.0), axis=2)
            # the bands from the hours at or above each edge (the last finite band's upper
            # limit inclusive: above the last edge, strictly); the edges increase
            edges = st.udi_lx
            n_e = len(edges)
            c = [count.ge(t) for t in edges[:-1]]
            c.append(count.gt(edges[-1]) if n_e > 1 else count.ge(edges[-1]))
            self.udi[0][:, pts] += n - c[0]
            for k in range(1, n_e + 1):
                self.udi[k][:, pts] += c[k - 1] - c[k] if k < n_e else c[k - 1]
            self.mean[:, pts] += np.sum(E, axis=2, dtype=np.float64)
            self.ase[pts] += np.sum(direct_sun_lx[:, occ] > st.ase_lx, axis=1)
        if st.en17037:
            day = np.flatnonzero(daylight)
            if len(day):
                E = open_lx[:, :, day]
                reached = {}
                for k, (_, et, etm) in enumerate(EN17037_LEVELS):
                    for j, t in enumerate((et, etm)):
                        if t not in reached:
                            reach = E >= t  # (R, S', h)
                            reached[t] = (np.sum(reach, axis=2), np.sum(reach, axis=1))
                        per_point, per_hour = reached[t]
                        self.en_point[k, j][:, pts] += per_point
                        self.en_hour[k, j][:, h_idx[day]] += per_hour

    def masks(self):
        """The hours (H,) bool added so far as occupied, EN 17037 daylight, blinds closed."""
        return self._occupied, self._daylight, self._closed

    def absorb(self, part: Tally, points: slice):
        """Add `part`, the tally of the points `points` of these S over the same hours (a
        chunk tallied on its own: per-point sums placed, per-hour sums added); the same
        sums as adding its blocks here with `points`."""
        for name in ("da", "cda", "mean"):
            getattr(self, name)[:, points] += getattr(part, name)
        self.extra_da[:, :, points] += part.extra_da
        self.udi[:, :, points] += part.udi
        self.ase[points] += part.ase
        self.en_point[..., points] += part.en_point
        self.en_hour += part.en_hour
        occupied, daylight, closed = part.masks()
        self._occupied |= occupied
        self._daylight |= daylight
        self._closed |= closed
        self.occupied_hours = int(self._occupied.sum())
        self.daylight_hours = int(self._daylight.sum())
        self.closed_hours = int(np.sum(self._occupied & self._closed))

    # -- results ------------------------------------------------------------------------
    def results(self) -> dict:
        """Every metric as mean ± standard error over randomisations, per point where it
        is a per-point quantity (module docstring)."""
        st = self.settings
        n = max(self.occupied_hours, 1)
        R = self.R

        def est(x):
            return jackknife(x)

        def pair(x):
            m, se = est(x)
            return {"mean": _num(m), "stderr": _num(se)}

        da = self.da / n
        sda = np.mean(da >= st.sda_share, axis=1)  # (R,)
        ase_h = self.ase
        ase_pts = ase_h >= st.ase_hours if st.ase_hours_inclusive else ase_h > st.ase_hours
        ase = float(np.mean(ase_pts))
        udi = self.udi / n
        out = {
            "occupied_hours": self.occupied_hours,
            "blinds_closed_hours": self.closed_hours,
            "sDA": {"threshold_lx": st.da_lx, "time_share": st.sda_share, **pair(sda)},
            "ASE": {
                "threshold_lx": st.ase_lx,
                "hours": st.ase_hours,
                "hours_inclusive": st.ase_hours_inclusive,
                "share": ase,
                "stderr": 0.0,
            },
            "DA": {
                "threshold_lx": st.da_lx,
                **pair(np.mean(da, axis=1)),
                "per_point": _pp(est(da)),
            },
            "cDA": {
                "threshold_lx": st.da_lx,
                **pair(np.mean(self.cda / n, axis=1)),
                "per_point": _pp(est(self.cda / n)),
            },
            "UDI": {
                "thresholds_lx": list(st.udi_lx),
                "bands": [_band_name(st.udi_lx, k) for k in range(len(st.udi_lx) + 1)],
                "mean_share": [pair(np.mean(u, axis=1)) for u in udi],
                "per_point": [_pp(est(u)) for u in udi],
            },
            "mean_occupied_lx": {
                **pair(np.mean(self.mean / n, axis=1)),
                "per_point": _pp(est(self.mean / n)),
            },
            "ASE_hours_per_point": ase_h.tolist(),
        }
        for k, t in enumerate(st.extra_da_lx):
            out.setdefault("DA_extra", []).append(
                {"threshold_lx": t, **pair(np.mean(self.extra_da[k] / n, axis=1))}
            )
        out["LEED"] = leed_points(sda[1:] if R >= 2 else sda, ase, float(est(sda)[0]))
        if st.en17037 and self.daylight_hours:
            out["EN17037"] = self._en17037(est)
        return out

    def _en17037(self, est) -> dict:
        nh = self.daylight_hours
        res = {"daylight_hours": nh, "per_hour_first": {}, "per_point_first": {}}
        level = {"per_hour_first": "none", "per_point_first": "none"}
        day = np.flatnonzero(self._daylight)
        for k, (name, et, etm) in enumerate(EN17037_LEVELS):
            # per hour first: the share of daylight hours that pass, per randomisation
            share = self.en_hour[k][:, :, day] / self.S  # (2, R, h)
            h_t = np.mean(share[0] >= 0.5, axis=1)
            h_tm = np.mean(share[1] >= 0.95, axis=1)
            # per point first: the share of points that reach the target in >= half the hours
            p_t = np.mean(self.en_point[k, 0] / nh >= 0.5, axis=1)
            p_tm = np.mean(self.en_point[k, 1] / nh >= 0.5, axis=1)
            ok_h = (h_t >= 0.5) & (h_tm >= 0.5)
            ok_p = (p_t >= 0.5) & (p_tm >= 0.95)
            for key, a, b, ok, ta, tb in (
                ("per_hour_first", h_t, h_tm, ok_h, 0.5, 0.5),
                ("per_point_first", p_t, p_tm, ok_p, 0.5, 0.95),
            ):
                ma, sa = est(a)
                mb, sb = est(b)
                res[key][name] = {
                    "target_lx": et,
                    "minimum_target_lx": etm,
                    "target_share": {"mean": _num(ma), "stderr": _num(sa), "needed": ta},
                    "minimum_target_share": {"mean": _num(mb), "stderr": _num(sb), "needed": tb},
                    "met_share_of_randomisations": float(np.mean(ok[1:] if len(ok) > 1 else ok)),
                }
                if np.mean(ok[1:] if len(ok) > 1 else ok) > 0.5:
                    level[key] = name
        res["per_hour_first"]["level"] = level["per_hour_first"]
        res["per_point_first"]["level"] = level["per_point_first"]
        return res


def leed_points(sda_shares, ase_share: float, sda_value: float | None = None) -> dict:
    """LEED v4 and v4.1 EQ Daylight option 1 points of one space from its sDA300/50% per
    randomisation (R,) (or jackknife replicate) and its ASE1000,250 share (module
    docstring); the points of `sda_value` (default their mean) and how many agree."""
    sda = np.atleast_1d(np.asarray(sda_shares, dtype=np.float64))

    def v4(s):
        if ase_share > 0.10:
            return 0
        return 3 if s >= 0.75 else 2 if s >= 0.55 else 0

    def v41(s):
        return 3 if s >= 0.75 else 2 if s >= 0.55 else 1 if s >= 0.40 else 0

    m = float(np.mean(sda)) if sda_value is None else float(sda_value)
    return {
        "v4": {
            "points": v4(m),
            "ase_limit": 0.10,
            "ase_ok": ase_share <= 0.10,
            "randomisations_agreeing": float(np.mean([v4(s) == v4(m) for s in sda])),
        },
        "v4.1": {
            "points": v41(m),
            "randomisations_agreeing": float(np.mean([v41(s) == v41(m) for s in sda])),
        },
    }


def _band_name(edges, k) -> str:
    if k == 0:
        return f"< {edges[0]:g} lx"
    if k == len(edges):
        return f"> {edges[-1]:g} lx" if len(edges) > 1 else f">= {edges[-1]:g} lx"
    hi = "<=" if k == len(edges) - 1 else "<"
    return f"{edges[k - 1]:g} <= E {hi} {edges[k]:g} lx"


def share_text(x: dict, scale: float = 100.0, unit: str = "%") -> str:
    """A metric of `results` ({"mean", "stderr"}) as text, e.g. "62.5 ± 1.2 %" (the error
    left out where there is none)."""
    se = x.get("stderr")
    return (
        f"{scale * x['mean']:.1f}" + (f" ± {scale * se:.1f}" if se is not None else "") + f" {unit}"
    )


def _num(x):
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0:
        return None if not math.isfinite(float(x)) else float(x)
    return [None if not math.isfinite(v) else float(v) for v in x]


def _pp(ms):
    return {"mean": _num(ms[0]), "stderr": _num(ms[1])}
