"""The sky: CIE and Perez standard skies (standard.py), the sun's position (solar.py),
environment maps (environment.py), and the daylight factor and sky component (daylight.py)."""
