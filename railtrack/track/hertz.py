"""Hertz point contact between wheel and rail (Johnson, *Contact Mechanics*, §4.2)."""
import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from ..errors import positive, require

__all__ = ["hertz_constant", "contact_stiffness"]


def hertz_constant(wheel_radius, rail_crown_radius, E, nu):
    """Constant ``C_c`` of ``F = C_c δ^(3/2)`` for a wheel on a rail crown, N/m^1.5.

    Wheel rolling radius and rail crown radius are the principal radii of the two
    bodies (the wheel tread is taken straight across, the rail straight along). Both
    bodies have Young's modulus ``E`` (Pa) and Poisson's ratio ``nu``. The ellipse
    eccentricity ``e`` solves ``B/A = (E(e)/(1 - e²) - K(e)) / (K(e) - E(e))`` exactly.
    """
    R1 = positive("wheel_radius", wheel_radius, "m")
    R2 = positive("rail_crown_radius", rail_crown_radius, "m")
    E = positive("E", E, "Pa")
    require(0 <= nu < 0.5, f"Poisson's ratio nu must be in [0, 0.5), got {nu}")
    A, B = sorted((1 / (2 * R1), 1 / (2 * R2)))
    E_star = E / (2 * (1 - nu ** 2))
    if B / A - 1 < 1e-5:
        # nearly circular: K − E cancels in the eccentricity equation (8.6e-6 error at
        # B/A − 1 = 1e-7); the sphere of the mean curvature is exact to 0.083 (B/A − 1)²
        return float(4 / 3 * E_star * np.sqrt(1 / (A + B)))
    ratio = B / A

    def g(m):  # m = e²
        return (ellipe(m) / (1 - m) - ellipk(m)) / (ellipk(m) - ellipe(m)) - ratio

    m = brentq(g, 1e-12, 1 - 1e-15, xtol=1e-15)
    K, Ee = ellipk(m), ellipe(m)
    # unit load: a³ = 3F(K - E)/(2π A E* e²), b = a√(1-e²), δ = p0 b K/E*, p0 = 3F/(2π a b)
    a = (3 * (K - Ee) / (2 * np.pi * A * E_star * m)) ** (1 / 3)
    b = a * np.sqrt(1 - m)
    delta = 3 / (2 * np.pi * a * b) * b * K / E_star
    return float(1.0 / delta ** 1.5)


def contact_stiffness(C_c, load):
    """Linearised Hertz stiffness ``dF/dδ = (3/2) C_c^(2/3) F^(1/3)`` at ``load``, N/m."""
    return 1.5 * C_c ** (2 / 3) * np.asarray(load, dtype=float) ** (1 / 3)
