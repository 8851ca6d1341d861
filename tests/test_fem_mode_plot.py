"""Mode-shape figures: deformed surface, title with frequency and type, PNG output."""
import numpy as np
import pytest
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from feeddrive.mbs_models.fem_mesh import box_section_mesh
from feeddrive.mbs_models.fem_modal import free_free_modes
from feeddrive.mbs_models.mode_plot import plot_fe_mode, plot_mode_shape


@pytest.fixture(scope="module")
def box():
    return box_section_mesh(2.0, 0.2, 0.2, 0.02, 0.02, element_size=0.25)


def test_fe_mode_figure_has_title_surface_and_png(box, tmp_path):
    path = tmp_path / "mode.png"
    fig = plot_fe_mode(box.mass_matrix, box.stiffness_matrix, box.nodes, box.triangles, 0, label="box", path=path)
    freqs, _ = free_free_modes(box.mass_matrix, box.stiffness_matrix, 1)
    title = fig.axes[0].get_title()
    assert title.startswith("box 1, ") and f"{freqs[0]:.1f} Hz" in title
    assert title.endswith(("bending-y", "bending-z", "torsion", "axial", "local"))
    colls = [c for c in fig.axes[0].collections if isinstance(c, Poly3DCollection)]
    assert len(colls) == 1 and len(colls[0].get_facecolors()) == box.triangles.shape[0]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_drawn_surface_is_the_deformed_mesh(box):
    shape = np.zeros(3 * box.n_nodes)
    shape[1::3] = 1.0  # pure translation in y
    fig = plot_mode_shape(box.nodes, box.triangles, shape, amplitude=0.1)
    diag = np.linalg.norm(np.ptp(box.nodes, axis=0))
    # drawn axes (x, z, y): the limits frame the deformed mesh, here the box (symmetric about
    # y = 0) moved up by amplitude * diagonal; x and z unchanged
    ax = fig.axes[0]
    assert np.mean(ax.get_zlim()) == pytest.approx(0.1 * diag, rel=1e-9)
    assert np.mean(ax.get_xlim()) == pytest.approx(0.0, abs=1e-12)
    assert np.mean(ax.get_ylim()) == pytest.approx(0.0, abs=1e-12)


def test_bad_plot_input_is_rejected(box):
    with pytest.raises(ValueError, match="nodes must be"):
        plot_mode_shape(box.nodes, box.triangles, np.zeros(5))
    with pytest.raises(ValueError, match="triangles must be"):
        plot_mode_shape(box.nodes, box.triangles + box.n_nodes, np.zeros(3 * box.n_nodes))
    with pytest.raises(ValueError, match="index must be"):
        plot_fe_mode(box.mass_matrix, box.stiffness_matrix, box.nodes, box.triangles, -1)
