"""Physical constants of the Earth (ground layer: imports nothing of mc).

One source of truth for every layer: the model builds its orbit from them and the analysis converts
times to orbits with them, without either importing the other.
"""

MU_EARTH_M3PS2 = 3.986004418e14
"""Earth's gravitational parameter, m^3/s^2 (IERS/EGM96 value; the paper's Earth model needs mu only)."""
R_EARTH_M = 6378137.0
"""Earth's equatorial radius, m (WGS-84); altitude is measured from it."""
