"""Rest-to-rest polynomials of paper eq. 8."""
import math
from fractions import Fraction

import numpy as np
import pytest

from feeddrive.flatness import rest_to_rest, rest_to_rest_coefficients


def solve_exact(r):
    """Independent derivation: Gaussian elimination in fractions of p(1) = 1, p^(k)(1) = 0."""
    n = r + 1
    powers = list(range(r + 1, 2 * r + 2))
    rows = [[Fraction(math.perm(i, k)) for i in powers] + [Fraction(int(k == 0))] for k in range(n)]
    for c in range(n):
        piv = next(i for i in range(c, n) if rows[i][c] != 0)
        rows[c], rows[piv] = rows[piv], rows[c]
        rows[c] = [v / rows[c][c] for v in rows[c]]
        for i in range(n):
            if i != c:
                rows[i] = [a - rows[i][c] * b for a, b in zip(rows[i], rows[c])]
    return [row[-1] for row in rows]


@pytest.mark.parametrize("r", range(1, 7))
def test_coefficients_solve_the_boundary_conditions_exactly(r):
    assert rest_to_rest_coefficients(r) == solve_exact(r)


def test_known_low_orders():
    assert rest_to_rest_coefficients(1) == [3, -2]
    assert rest_to_rest_coefficients(2) == [10, -15, 6]
    assert rest_to_rest_coefficients(4) == [126, -420, 540, -315, 70]


@pytest.mark.parametrize("r", range(1, 7))
def test_rest_at_both_ends_and_exact_values(r):
    t_S, t_E, y_S, y_E = 0.1, 0.6, -0.2, 0.35
    eps = 1e-4 * (t_E - t_S)
    t = np.array([t_S - 0.05, t_S, t_S + eps, 0.35, t_E - eps, t_E, t_E + 0.05])
    Y = rest_to_rest(r, t, t_S, t_E, y_S, y_E)
    assert Y.shape == (max(r, 4) + 1, t.size)
    assert Y[0, 0] == Y[0, 1] == y_S and Y[0, -2] == Y[0, -1] == y_E   # exact, constant outside
    assert np.all(Y[1:, [0, -1]] == 0)
    # just inside, derivative k (1..r) is the leading term gamma_{r+1} (r+1)!/(r+1-k)! (eps/t_T)^(r+1-k)
    # (by symmetry at both ends; factor 2 covers the next term, relatively O(eps))
    dy, t_T = y_E - y_S, t_E - t_S
    gammas = rest_to_rest_coefficients(r)
    for k in range(1, r + 1):
        lead = float(gammas[0]) * math.perm(r + 1, k) * (eps / t_T) ** (r + 1 - k)
        bound = abs(dy) / t_T ** k * 2 * lead
        assert abs(Y[k, 2]) < bound and abs(Y[k, 4]) < bound, (r, k)
    # continuity of the value at both ends: leading term plus rounding of y_S + dy p (1e-15)
    lead = float(gammas[0]) * (eps / t_T) ** (r + 1)
    assert abs(Y[0, 2] - y_S) < abs(dy) * (2 * lead + 1e-15)
    assert abs(Y[0, 4] - y_E) < abs(dy) * (2 * lead + 1e-15)


@pytest.mark.parametrize("r", [1, 3, 4, 6])
def test_rows_are_derivatives_of_each_other(r):
    # integrate row k+1 with a fine cumulative Simpson rule and compare to row k; the grid error
    # O(h^4 y^(k+5)) is below 1e-8 of the row's peak for 20001 samples
    from scipy.integrate import cumulative_simpson
    t = np.linspace(0.0, 1.0, 20001)
    Y = rest_to_rest(r, t, 0.1, 0.9, 1.0, 3.0, n_derivs=r + 1)
    for k in range(r):
        integral = Y[k, 0] + cumulative_simpson(Y[k + 1], x=t, initial=0.0)
        assert np.max(np.abs(integral - Y[k])) < 1e-8 * np.max(np.abs(Y[k])), k


def test_degree_is_2r_plus_1():
    r = 3
    t = np.linspace(0.2, 0.8, 7)
    Y = rest_to_rest(r, t, 0.0, 1.0, 0.0, 1.0, n_derivs=2 * r + 2)
    top = Y[2 * r + 1, 1:-1]
    np.testing.assert_allclose(top, top[0], rtol=1e-12)           # constant highest derivative
    assert top[0] == pytest.approx(float(rest_to_rest_coefficients(r)[-1]) * math.factorial(2 * r + 1))
    assert np.all(Y[2 * r + 2] == 0)


def test_default_rows_and_descending_move():
    t = np.linspace(0, 1, 11)
    assert rest_to_rest(4, t, 0, 1, 0, 1).shape == (5, 11)
    assert rest_to_rest(2, t, 0, 1, 0, 1).shape == (5, 11)
    assert rest_to_rest(6, t, 0, 1, 0, 1).shape == (7, 11)
    up, down = rest_to_rest(4, t, 0, 1, 0, 1), rest_to_rest(4, t, 0, 1, 1, 0)
    np.testing.assert_allclose(down[0], 1 - up[0], atol=1e-15)
    np.testing.assert_allclose(down[1:], -up[1:], atol=1e-15)


@pytest.mark.parametrize("args, key", [
    ((0, [0.0, 1.0], 0, 1, 0, 1), "r"), ((2.5, [0.0, 1.0], 0, 1, 0, 1), "r"),
    ((4, [0.0, 1.0], 1, 1, 0, 1), "t_E"), ((4, [0.0, np.nan], 0, 1, 0, 1), "t"),
    ((4, [0.0, 1.0], 0, 1, np.nan, 1), "y_S"), ((4, [[0.0, 1.0]], 0, 1, 0, 1), "t")])
def test_bad_input(args, key):
    with pytest.raises(ValueError, match=key):
        rest_to_rest(*args)
