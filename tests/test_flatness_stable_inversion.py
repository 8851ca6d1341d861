"""Exact discretisation of the first-order zero dynamics."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from feeddrive.flatness.stable_inversion import integrate_zero_dynamics, phi_functions


@pytest.mark.parametrize("z", [-1e-8, -0.3, -1.9, -2.1, -7.0, -300.0, 0.5])
def test_phi_functions_match_their_integral_definition(z):
    # phi_j(z) = 1/(j-1)! int_0^1 exp((1-s) z) s^(j-1) ds, quad to 1e-13
    phi = phi_functions(np.array([z]), 6)[:, 0]
    assert phi[0] == pytest.approx(math.exp(z), rel=1e-15)
    for j in range(1, 7):
        ref = quad(lambda s: math.exp((1 - s) * z) * s ** (j - 1), 0, 1, epsabs=0,
                   epsrel=1e-13)[0] / math.factorial(j - 1)
        assert phi[j] == pytest.approx(ref, rel=1e-12), j


@pytest.mark.parametrize("alpha, n", [(-1e6, 201), (-2e4, 401), (-1.0, 401)])
def test_sinusoidal_forcing_against_closed_form(alpha, n):
    # xi' = alpha xi + B sin(w t), xi(0) = 0 (rest: beta(0) = 0):
    # xi = B (-alpha sin wt - w cos wt)/(alpha^2 + w^2) + B w/(alpha^2 + w^2) exp(alpha t).
    # Quintic Hermite error ~ (w h)^6 / 6! relative: (20 * 2.5e-3)^6 / 720 ~ 2e-11 -> 1e-9.
    B, w = 3.0, 20.0
    t = np.linspace(0.0, 1.0, n)
    beta, dbeta, ddbeta = B * np.sin(w * t), B * w * np.cos(w * t), -B * w * w * np.sin(w * t)
    xi, dxi, ddxi = integrate_zero_dynamics(t, alpha, beta, dbeta, ddbeta)
    den = alpha ** 2 + w ** 2
    exact = B * (-alpha * np.sin(w * t) - w * np.cos(w * t)) / den + B * w / den * np.exp(alpha * t)
    scale = np.max(np.abs(exact))
    assert np.max(np.abs(xi - exact)) < 1e-9 * scale
    np.testing.assert_allclose(dxi, alpha * xi + beta, rtol=0, atol=1e-8 * np.max(np.abs(beta)))
    d_exact = B * w * (-alpha * np.cos(w * t) + w * np.sin(w * t)) / den \
        + alpha * B * w / den * np.exp(alpha * t)
    assert np.max(np.abs(dxi - d_exact)) < 1e-8 * np.max(np.abs(d_exact))
    dd_exact = alpha * d_exact + dbeta
    assert np.max(np.abs(ddxi - dd_exact)) < 1e-8 * np.max(np.abs(dd_exact))


def test_unstable_zero_dynamics_is_refused():
    t = np.linspace(0, 1, 5)
    z = np.zeros(5)
    with pytest.raises(ValueError, match="alpha"):
        integrate_zero_dynamics(t, 0.5, z, z, z)
