"""Beam-mode classification on synthetic displacement fields of a box-section point cloud."""
import numpy as np
import pytest

from feeddrive.mbs_models.fem_mode_type import classify_mode

X, Y, Z = np.meshgrid(np.linspace(0, 2, 21), np.linspace(-0.2, 0.2, 5), np.linspace(-0.2, 0.2, 5), indexing="ij")
P = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


def field(ux, uy, uz):
    return np.column_stack([ux, uy, uz]).ravel()


def test_euler_bernoulli_bending_is_bending():
    w = np.sin(np.pi * P[:, 0] / 2)
    slope = np.pi / 2 * np.cos(np.pi * P[:, 0] / 2)
    mt = classify_mode(P, field(-P[:, 1] * slope, w, 0 * w))  # plane sections stay plane
    assert mt.kind == "bending-y" and mt.beam_fraction == pytest.approx(1.0, abs=1e-12)
    assert classify_mode(P, field(-P[:, 2] * slope, 0 * w, w)).kind == "bending-z"


def test_twist_and_axial_and_distortion():
    phi = np.sin(np.pi * P[:, 0] / 2)
    assert classify_mode(P, field(0 * phi, -phi * P[:, 2], phi * P[:, 1])).kind == "torsion"
    assert classify_mode(P, field(phi, 0 * phi, 0 * phi)).kind == "axial"
    # section distortion (walls breathing in and out) is no rigid section motion
    breathe = np.sin(np.pi * P[:, 0] / 2) * np.sign(P[:, 1]) * (np.abs(P[:, 1]) > 0.15)
    mt = classify_mode(P, field(0 * breathe, breathe, 0 * breathe))
    assert mt.kind == "local" and mt.beam_fraction < 0.5
    # sections rotating without deflection (a plate leaning along x) is not beam bending
    lean = P[:, 1] * np.cos(np.pi * P[:, 0] / 2)
    assert classify_mode(P, field(lean, 0 * lean, 0 * lean)).kind == "local"


def test_bad_input():
    with pytest.raises(ValueError, match="zero mode shape"):
        classify_mode(P, np.zeros(P.size))
    with pytest.raises(ValueError, match="axis must be"):
        classify_mode(P, np.ones(P.size), axis=3)
