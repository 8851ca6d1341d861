"""Shared pytest set-up: a non-interactive matplotlib backend; Exudyn's renderer is never started.

Shared fixtures: the reference machine with coarse flexible bodies (0.4 m elements, 4 + 4
eigenmodes) and its modal models, built once per session for the flexible-machine tests.
"""
import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def coarse_flexible_machine():
    from feeddrive import load_machine, reference_machine_path

    m = load_machine(reference_machine_path())
    return m.with_values({"structure.modal.element_size": 0.4, "structure.modal.bridge_eigenmodes": 4,
                          "structure.modal.slide_eigenmodes": 4})


@pytest.fixture(scope="session")
def coarse_modal_models(coarse_flexible_machine):
    from feeddrive.mbs_models.fem_modal import bridge_modal_model, slide_modal_model

    s = coarse_flexible_machine.structure
    return {"slide": slide_modal_model(s.slide, s.material, s.modal),
            "bridge": bridge_modal_model(s.bridge, s.material, s.modal)}
