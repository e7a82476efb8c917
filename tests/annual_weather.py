"""Synthetic weather years for the annual tests and benchmarks: a calendar year of hourly
irradiances at a site, random clear and overcast hours (seeded), written as EPW."""
from __future__ import annotations

import numpy as np

from luxmap.core.annual.hourly_sky import sun_positions
from luxmap.core.annual.weather import Weather, calendar


def synthetic_weather(latitude_deg=52.3, longitude_deg=4.8, utc_offset_h=1.0, seed=1,
                      clear_share=0.4, name="synthetic") -> Weather:
    """8760 hours: DNI 850 sin(h)^0.3 W/m² in clear hours (share `clear_share`), else 0;
    DHI 20 + (80 clear | 250 overcast) sin(h) W/m² while the sun is above −4°; dew point
    8 °C (every 7th day missing in no hour)."""
    m, d, h = calendar()
    g = np.random.default_rng(seed)
    nan = np.full(8760, np.nan)
    w = Weather(m, d, h, np.zeros(8760), np.zeros(8760), np.full(8760, 8.0), nan.copy(), nan.copy(),
                nan.copy(), latitude_deg, longitude_deg, utc_offset_h, 0.0, name)
    _, alt, _ = sun_positions(w)
    s = np.maximum(np.sin(np.radians(alt)), 0.0)
    clear = g.random(8760) < clear_share
    w.direct_normal_wm2 = np.round(np.where(clear & (alt > 0), 850.0 * s ** 0.3, 0.0))
    w.diffuse_horizontal_wm2 = np.round(np.where(alt > -4.0, 20.0 + np.where(clear, 80.0, 250.0) * s, 0.0))
    return w
