"""The fast configurations give the results of the straightforward one, so speed never
silently changes results.

Runs on the rigid variant (the same code paths as the flexible machine: assembly, linearisation,
sampled LTI, coupling, solver settings; a few seconds in all), backlash off (the linearised model
has the meshes in contact), at Y = 0, A = 0 with a 10 um Y and a 20 urad A setpoint step, A speed
gain 0.525 N m s/rad (the machine file's 2.1 is unstable on the flexible machine, see
bench/bench_performance.py).

Fast paths checked against the straightforward configuration (c) = nonlinear Exudyn, full Newton,
numerical Jacobians, mechanics step = current cycle:

* the sampled LTI model (exact zero-order hold at the current cycle) with the controller bank:
  control deviations within 4 % of their peak (the machine starts at rest, so the peak is the
  step's own, not a static sag pulled back: measured 2.8 % Y, 2.9 % A). The remainder is (c)'s own
  time-discretisation error at the current cycle: closing the same loops around Exudyn with 2 and 4
  mechanics sub-steps per current cycle (torques held over the cycle), the deviation from the LTI
  result halves with each halving of the step (first order: the integrator sees a torque held
  over a step as acting half a step late), and the Richardson extrapolation of the two finest runs
  equals the LTI result to 0.2 % of the peak (measured 0.006 % Y, 0.04 % A). Open loop, replaying
  the same torques, Exudyn at a quarter of the step comes 4x closer to the LTI result, and the
  sampled model's modal frequencies equal the linearisation's;
* Exudyn with solver "fast" / "default" (modified Newton, tolerances, idle connectors off):
  following errors within 0.01 % of their peak.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from feeddrive import load_machine, reference_machine_path
from feeddrive.control.bank import ControllerBank
from feeddrive.control.setpoints import AxisSetpoints
from feeddrive.control.substep import SubstepPredictor
from feeddrive.mbs_models.assembly import build_machine
from feeddrive.mbs_models.linearize import modal_analysis
from feeddrive.simulation.lti_engine import sampled_linear_model, simulate_linear
from feeddrive.pose import Pose
from feeddrive.simulation.exudyn_engine import simulate
from feeddrive.mbs_models.solver_settings import SOLVERS, apply_solver

T = 0.03
A_KPN = 0.525


@pytest.fixture(scope="module")
def machine():
    return load_machine(reference_machine_path())


@pytest.fixture(scope="module")
def model(machine):
    return build_machine(machine, Pose(y=0.0, a_deg=0.0), model="rigid", backlash=False)


@pytest.fixture(scope="module")
def sampled(model):
    return sampled_linear_model(model)


def _bank(machine, model, t_end=T):
    sp = [AxisSetpoints("Y", position=(np.array([0, 0.005, 0.0055, 0.006, 10.0]), np.array([0, 0, 5e-6, 10e-6, 10e-6]))),
          AxisSetpoints("A", position=(np.array([0, 0.01, 0.0105, 0.011, 10.0]), np.array([0, 0, 1e-5, 2e-5, 2e-5])))]
    ov = {n: {"K_pn": A_KPN} for n, d in machine.drives.items() if d.axis == "A"}
    return ControllerBank.from_machine(machine, sp, t_end=t_end + 0.01, drive_overrides=ov,
                                       initial_torque=dict(zip(model.drives, model.holding_torques)))


def _fe_dev(bank, ref):
    out = {}
    for n in ref.drive_names:
        fr = ref.log.drive(n).control_deviation
        fa = bank.log.drive(n).control_deviation[:fr.size]
        out[n] = float(np.max(np.abs(fa - fr)) / np.max(np.abs(fr)))
    return out


@pytest.fixture(scope="module")
def reference_run(machine, model):
    bank = _bank(machine, model)
    res = simulate(model, T, controller=bank, solver="reference")
    return bank, res


@pytest.fixture(scope="module")
def lti_run(machine, model, sampled):
    bank = _bank(machine, model)
    res = simulate_linear(model, T, controller=bank, sampled=sampled)
    return bank, res


def test_lti_with_bank_matches_the_straightforward_run(machine, reference_run, lti_run):
    bank_c, res_c = reference_run
    bank_a, res_a = lti_run
    assert bank_a.n_calls == bank_c.n_calls == res_c.steps  # one bank call per current cycle in both
    dev = _fe_dev(bank_a, bank_c)
    for n, d in dev.items():
        limit = 0.04
        assert d < limit, (n, dev)
    # the peaks are real motions, not noise: the Y step and the A step
    assert np.max(np.abs(bank_c.log.drive("Y1").control_deviation)) > 5e-6
    assert np.ptp(res_c["encoder:left"]) > 1e-5
    # same signals, same shapes
    assert set(res_c.signals) <= set(res_a.signals)
    for k in ("scale:Y1", "encoder:left", "wcp:y", "canting"):
        assert res_a[k].shape == res_c[k].shape
    for k in ("scale:Y1", "encoder:left", "wcp:y"):
        assert np.max(np.abs(res_a[k] - res_c[k])) < 0.02 * np.ptp(res_c[k]), k
    assert np.max(np.abs(res_a.torque - res_c.torque)) < 0.05 * np.ptp(res_c.torque, axis=0).max()


def test_the_remainder_is_the_reference_integrators_step_error(model, lti_run):
    """Replaying the LTI run's torques open loop: Exudyn converges to the LTI result as its step shrinks."""
    _, res_a = lti_run
    U, h = res_a.torque, res_a.step
    f = lambda t: U[min(int(math.floor(t / h + 1e-6)), len(U) - 1)]  # noqa: E731
    dev = {}
    for div in (1, 4):
        model.set_motor_torques(U[0])
        r = simulate(model, T, step=h / div, torques=f, solver="default")
        dev[div] = {k: float(np.max(np.abs(r[k][::div] - res_a[k])) / np.ptp(res_a[k]))
                    for k in ("scale:Y1", "motor_speed:Y1", "encoder:left", "motor_speed:A_left_main")}
    for k in dev[1]:
        assert dev[4][k] < 0.01, (k, dev)
        assert dev[4][k] < 0.5 * dev[1][k], (k, dev)


def test_closed_loop_exudyn_converges_to_the_lti_result(machine, model, lti_run):
    """Mechanics sub-steps (step = cycle / m, torques held over the cycle): first-order convergence
    of the nonlinear closed loop to the sampled LTI closed loop, and Richardson agreement."""
    bank_l, _ = lti_run
    Tc = machine.sampling.current_cycle
    banks, dev = {}, {}
    for m in (1, 2, 4):
        bank = _bank(machine, model)
        res = simulate(model, T, step=Tc / m, controller=bank, solver="default")
        assert res.steps == m * bank.n_calls  # the bank runs once per current cycle
        assert res.torque.shape == (bank.n_calls, len(model.drives))
        assert np.allclose(np.diff(res.torque_t), Tc)
        banks[m], dev[m] = bank, _fe_dev(bank, bank_l)
    for n in bank_l.drive_names:
        assert 1.7 < dev[1][n] / dev[2][n] < 2.4, (n, dev)  # first order in the step
        assert 1.7 < dev[2][n] / dev[4][n] < 2.4, (n, dev)
        f2, f4 = banks[2].log.drive(n).control_deviation, banks[4].log.drive(n).control_deviation
        fl = bank_l.log.drive(n).control_deviation
        extrapolated = 2.0 * f4 - f2
        assert np.max(np.abs(extrapolated - fl)) < 2e-3 * np.max(np.abs(fl)), n


def test_coupling_rejects_steps_that_do_not_fit_the_current_cycle(machine, model):
    from feeddrive.simulation.exudyn_coupling import CouplingError

    Tc = machine.sampling.current_cycle
    for step in (0.7 * Tc, 1.5 * Tc, Tc / 2.5):
        with pytest.raises(CouplingError, match="current cycle"):
            simulate(model, 0.001, step=step, controller=_bank(machine, model, 0.001))


def test_sampled_model_has_the_linearisation_frequencies(model, sampled):
    ma = modal_analysis(model, sampled.linear_model)
    f_lin = np.array([f for f in ma.frequencies_hz if f > 1.0])
    lam = np.linalg.eigvals(sampled.Phi).astype(complex)
    s = np.log(lam) / sampled.step
    f_lti = np.sort((np.abs(s) / (2 * np.pi))[(s.imag > 0) & (np.abs(s) > 2 * np.pi)])
    n = min(len(f_lin), len(f_lti), 8)
    assert n >= 4
    assert np.allclose(f_lti[:n], f_lin[:n], rtol=2e-3), (f_lti[:n], f_lin[:n])


def test_exudyn_fast_solver_matches_reference(machine, model, reference_run):
    bank_c, res_c = reference_run
    for solver in ("fast", "default"):
        bank = _bank(machine, model)
        res = simulate(model, T, controller=bank, solver=solver)
        dev = _fe_dev(bank, bank_c)
        assert max(dev.values()) < 1e-4, (solver, dev)
        assert np.max(np.abs(res["scale:Y1"] - res_c["scale:Y1"])) < 1e-4 * np.ptp(res_c["scale:Y1"])


def test_idle_encoder_connectors_are_restored_and_change_nothing(machine, model, monkeypatch):
    import feeddrive.mbs_models.solver_settings as sset

    enc = [d.encoder for d in model.drives.values() if d.encoder is not None]
    assert enc
    runs = []
    for off in (True, False):
        if not off:
            monkeypatch.setattr(sset, "deactivate_idle_connectors", lambda m: [])
        bank = _bank(machine, model, 0.01)
        runs.append(simulate(model, 0.01, controller=bank))
        assert all(model.mbs.GetObject(e)["activeConnector"] for e in enc)
    for k in ("motor_angle:A_left_main", "motor_speed:A_left_sub", "scale:Y2"):
        assert np.allclose(runs[0][k], runs[1][k], rtol=0, atol=1e-12 * max(1.0, np.abs(runs[1][k]).max()))


def test_solver_configurations(machine):
    from feeddrive.simulation.exudyn_engine import dynamic_settings

    ss = apply_solver(dynamic_settings(0.01, 62.5e-6), "reference")
    assert not ss.timeIntegration.newton.useModifiedNewton
    assert ss.timeIntegration.newton.numericalDifferentiation.forODE2
    ss = apply_solver(dynamic_settings(0.01, 62.5e-6), "fast")
    assert ss.timeIntegration.newton.useModifiedNewton and not ss.timeIntegration.adaptiveStep
    with pytest.raises(ValueError, match="solver"):
        apply_solver(dynamic_settings(0.01, 62.5e-6), "turbo")
    assert SOLVERS == ("default", "fast", "reference")


def test_simulate_linear_holds_and_partial_bank(machine, model, sampled):
    rest = simulate_linear(model, 0.01, torques="holding", sampled=sampled)
    for k in ("scale:Y1", "encoder:left", "motor_angle:A_left_main"):
        assert np.ptp(rest[k]) < 1e-12
    full = _bank(machine, model, 0.01)
    y_only = ControllerBank(tuple(p for p in full.pars if p.axis == "Y"), None,
                            [g for g in full.gantry_pars if g.guide.startswith("Y")], (), t_end=0.02,
                            initial_torque={n: float(v) for n, v in zip(model.drives, model.holding_torques)
                                            if n.startswith("Y")})
    r = simulate_linear(model, 0.01, controller=y_only, sampled=sampled)
    ia = list(model.drives).index("A_left_main")
    assert np.all(r.torque[:, ia] == model.holding_torques[ia])
    assert y_only.n_calls == r.steps


class _InertiaBank:
    """A fake bank: constant torque, records the speeds it is given."""

    def __init__(self, torque, J):
        self.drive_names, self.cycle = ("X",), 62.5e-6
        self.pars = (type("P", (), {"inertia": J, "motor_per_load": 2.0})(),)
        self.torque, self.speeds, self.angles = torque, [], []

    def step(self, t, a, w, p, n_cycles=1):
        self.speeds.append(float(w[0]))
        self.angles.append(float(a[0]))
        return np.array([self.torque])


def test_inertia_predictor_integrates_the_motor_exactly():
    bank = _InertiaBank(torque=3.0, J=0.01)
    sp = SubstepPredictor(bank, 8, initial_load_torque=[1.0])
    mean = sp.step(0.0, np.array([0.5]), np.array([2.0]), np.array([0.0]))
    assert mean == pytest.approx([3.0])
    tc = bank.cycle * np.arange(8)
    alpha = (3.0 - 1.0) / 0.01
    assert np.allclose(bank.speeds, 2.0 + alpha * tc)
    assert np.allclose(bank.angles, 0.5 + 2.0 * tc + 0.5 * alpha * tc ** 2)
    # the next step estimates the load torque from the speed change and the applied torque
    sp.step(8 * bank.cycle, np.array([0.0]), np.array([2.0 + (3.0 - 1.5) / 0.01 * 8 * bank.cycle]), np.array([0.0]))
    assert sp.load_torque == pytest.approx([1.5])


def test_coupling_inertia_predictor_with_two_cycles(machine, model, reference_run):
    bank_c, _ = reference_run
    bank = _bank(machine, model)
    res = simulate(model, T, step=2 * machine.sampling.current_cycle, controller=bank, predictor="inertia")
    assert bank.n_calls == 2 * res.steps
    dev = _fe_dev(bank, bank_c)
    assert max(dev[n] for n in dev if n.startswith("Y")) < 0.045, dev
    with pytest.raises(ValueError, match="predictor"):
        simulate(model, 0.001, controller=_bank(machine, model, 0.001), predictor="crystal-ball")


def test_without_numba_the_python_loop_runs(machine, model, sampled, lti_run, monkeypatch):
    from feeddrive.control import bank_kernel

    bank_l, res_l = lti_run
    monkeypatch.setattr(bank_kernel, "numba", None)
    assert not bank_kernel.available() and not bank_kernel.supports(bank_l)
    bank = _bank(machine, model)
    res = simulate_linear(model, T, controller=bank, sampled=sampled)  # compiled=None: falls back
    np.testing.assert_allclose(res["scale:Y1"], res_l["scale:Y1"], rtol=0, atol=1e-12 * np.ptp(res_l["scale:Y1"]))
    with pytest.raises(ValueError, match="numba"):
        simulate_linear(model, T, controller=_bank(machine, model), sampled=sampled, compiled=True)
