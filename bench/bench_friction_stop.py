"""The Exudyn machine's friction items against the friction element's law: a contact that comes to
rest without reversing, and one that reverses (the law's hysteresis loop).

Plain script, prints figures (CPU times by ``time.process_time``):

    python bench/bench_friction_stop.py
    python bench/bench_friction_stop.py --axis A --mass 483 --speed 0.05 --steps 2e-4,1e-4,5e-5,2.5e-5
    python bench/bench_friction_stop.py --scale 0.75 --mass 2000 --speed 0.03 --steps 2e-4,1e-4,5e-5,2.5e-5

One mass (5000 kg) on the guides' friction element of the reference machine (1200 N, pre-sliding
5 um, bristle damping 2e4 N s/m), with the Exudyn machine's items
(:func:`feeddrive.mbs_models.friction_connectors.add_friction_contact`: a spring-damper for the
stick mode, a load for the slip mode) stepped by the law once per solver step
(:class:`feeddrive.simulation.exudyn_friction.ExudynFriction`), step 0.1 ms, against the law
stepped as the lumped plant steps it (:meth:`~feeddrive.physics.friction.CoulombFriction.step`,
the same step and applied force).

* stop: sliding at 0.01 m/s, brought to rest between 0.02 s and 0.08 s by a force that follows a
  rest-to-rest deceleration (degree 7) plus the friction's sliding force, which stays applied
  after the stop, as a feedforward's friction compensation does. The motion does not reverse, so
  the bristle stays at its limit, the friction force stays ``F_c`` and balances the applied
  force. Printed at some instants: the mass's travel from where the law stops it and the friction
  force, in Exudyn and in the law.
* reversal: from rest (bristle unloaded), the speed ramped to +1 mm/s, reversed to -1 mm/s and
  brought to rest (rest-to-rest speed changes of degree 7) by the force of that motion's inertia
  and the law's force along it (:meth:`~feeddrive.physics.friction.CoulombFriction.along`). Printed:
  the friction force against the displacement through the reversal, and the largest difference of
  the force between Exudyn and the law at the same instant over the run (per cent of ``F_c``), the
  law stepped and the law integrated along Exudyn's own motion.

Options (other cases than the shipped one): ``--axis A`` the bearings' element (N m, rad; the
mass an inertia, kg m^2), ``--scale`` its force, stiffness and damping scaled
(:meth:`~feeddrive.physics.friction.CoulombFriction.scaled`), ``--mass``, ``--speed`` (the stop's
sliding speed); ``--steps`` a list of steps: the stop alone at each, its travel after the stop and
its force (how the items' departure from the law falls with the step).
"""
from __future__ import annotations

import argparse
import sys
import time

sys.exudynFast = True  # before the first import of exudyn

import numpy as np  # noqa: E402

MASS, STEP, SPECTRAL_RADIUS = 5000.0, 1e-4, 0.9
STOP = dict(speed=0.01, t_end=0.2, t_brake=0.02, t_stop=0.08)
REVERSAL = dict(speed=1e-3, t_end=0.2)


def exudyn_run(law, applied, t_end: float, speed: float = 0.0, mass: float = MASS, step: float = STEP):
    """The mass on the Exudyn machine's friction items: (t, x, v, friction force, mode switches) at
    each step's start (the force: of the step ending there), the force ``applied(t)``
    (N) held over each step from its start, the mass starting at ``speed`` (m/s), the contact at
    rest (sliding in the sense of a non-zero ``speed``);
    :func:`feeddrive.simulation.friction_probe.mass_on_friction_contact`."""
    from feeddrive.simulation.friction_probe import mass_on_friction_contact

    return mass_on_friction_contact(law, applied, t_end, speed, mass, step, SPECTRAL_RADIUS)


def law_run(law, applied, t_end: float, speed: float = 0.0, mass: float = MASS, step: float = STEP):
    """The same mass with the law stepped as the lumped plant steps it: (t, x, force), at each step's end."""
    t = np.arange(0.0, t_end, step)
    x, v = 0.0, speed
    z = np.array([np.sign(speed) * law.presliding_range])
    xs, fs = np.empty(t.size), np.empty(t.size)
    for k in range(t.size):
        f, z = law.step(v, step, z)
        a = (applied(t[k]) - f) / mass
        x, v = x + v * step + 0.5 * a * step ** 2, v + a * step
        xs[k], fs[k] = x, f
    return t + step, xs, fs


def stop_runs(law, mass: float, speed: float, step: float):
    """The stop of :data:`STOP` from ``speed``: ``(exudyn, law, cpu)``, the traces of
    :func:`exudyn_run` and :func:`law_run` under the same braking force (the sliding force plus a
    rest-to-rest deceleration of degree 7, sampled at ``step``) and Exudyn's CPU time, s."""
    from feeddrive.flatness import rest_to_rest

    p = STOP
    t = np.arange(0.0, p["t_end"] + step, step)
    deceleration = rest_to_rest(3, t, p["t_brake"], p["t_stop"], speed, 0.0)[1]

    def braking(s: float) -> float:
        return law.force + mass * float(np.interp(s, t, deceleration))

    c0 = time.process_time()
    exudyn = exudyn_run(law, braking, p["t_end"], speed, mass, step)
    cpu = time.process_time() - c0
    return exudyn, law_run(law, braking, p["t_end"], speed, mass, step), cpu


def travel_after_stop(t, x) -> float:
    """The largest travel from the position at ``STOP["t_stop"]`` after it, m."""
    return float(np.max(np.abs(x[t >= STOP["t_stop"]] - np.interp(STOP["t_stop"], t, x))))


def stop_convergence(law, mass: float, speed: float, steps) -> None:
    """The stop alone at each step of ``steps``: the Exudyn items' travel after the stop (per cent
    of the pre-sliding range; the stepped law's) and their force's largest departure from ``F_c``."""
    for step in steps:
        (t_exu, x_exu, _, f_exu, switches), (t_law, x_law, _), _ = stop_runs(law, mass, speed, step)
        after = t_exu >= STOP["t_stop"]
        travel, travel_law = travel_after_stop(t_exu, x_exu), travel_after_stop(t_law, x_law)
        print(f"step {step:g} s: after the stop Exudyn's mass travels {100 * travel / law.presliding_range:.2f} % "
              f"of the pre-sliding range (the stepped law's {100 * travel_law / law.presliding_range:.2f} %), its "
              f"friction force at most {100 * np.max(np.abs(f_exu[after] - law.force)) / law.force:.3f} % off F_c "
              f"({switches} switches)")


def main(argv=None) -> int:
    from feeddrive import load_machine, reference_machine_path
    from feeddrive.flatness import rest_to_rest

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--axis", choices=("Y", "A"), default="Y")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--mass", type=float, default=MASS)
    ap.add_argument("--speed", type=float, default=STOP["speed"])
    ap.add_argument("--steps", default="", help="comma-separated steps, s: the stop alone at each")
    args = ap.parse_args(argv)
    law = load_machine(reference_machine_path()).friction(args.axis)
    if args.scale != 1.0:
        law = law.scaled(args.scale)
    if args.steps:
        print(f"friction {law.force:g}, pre-sliding {law.presliding_range:g}, bristle damping {law.damping:g} "
              f"({args.axis}: N, m, N s/m or N m, rad, N m s/rad); mass {args.mass:g}, stop from {args.speed:g}")
        stop_convergence(law, args.mass, args.speed, [float(v) for v in args.steps.split(",")])
        return 0
    if (args.axis, args.scale, args.mass, args.speed) != ("Y", 1.0, MASS, STOP["speed"]):
        raise SystemExit("bench_friction_stop: --axis, --scale, --mass and --speed need --steps")
    print(f"friction {law.force:g} N, pre-sliding {law.presliding_range:g} m, bristle damping {law.damping:g} N s/m; "
          f"mass {MASS:g} kg, step {STEP:g} s")

    # ---- stop without reversal
    p = STOP
    (t_exu, x_exu, _, f_exu, switches), (t_law, x_law, f_law), cpu = stop_runs(law, MASS, p["speed"], STEP)
    x_stop = float(np.interp(p["t_stop"], t_law, x_law))
    print(f"stop: from {p['speed']:g} m/s to rest at {p['t_stop']:g} s (Exudyn {cpu:.2f} CPU s, {switches} switches)")
    for s in (0.07, 0.08, 0.085, 0.1, 0.15, 0.2):
        print(f"t {s:5.3f} s: Exudyn travel {1e6 * (np.interp(s, t_exu, x_exu) - x_stop):+9.3f} um, friction "
              f"{np.interp(s, t_exu, f_exu):+8.1f} N; law {1e6 * (np.interp(s, t_law, x_law) - x_stop):+7.3f} um, "
              f"{np.interp(s, t_law, f_law):+8.1f} N")
    after = t_exu >= p["t_stop"]
    x_exu_stop = float(np.interp(p["t_stop"], t_exu, x_exu))
    travel = travel_after_stop(t_exu, x_exu)
    print(f"after the stop: Exudyn's mass stops {1e6 * (x_exu_stop - x_stop):+.3f} um from the law's and travels "
          f"at most {1e6 * travel:.3f} um from there ({100 * travel / law.presliding_range:.1f} % of the pre-sliding "
          f"range), friction force {np.min(f_exu[after]):.1f}..{np.max(f_exu[after]):.1f} N "
          f"(at most {100 * np.max(np.abs(f_exu[after] - law.force)) / law.force:.2f} % off F_c)")

    # ---- reversal: the hysteresis loop
    p = REVERSAL
    t = np.arange(0.0, p["t_end"] + STEP, STEP)
    v = sum(rest_to_rest(3, t, t0, t1, v0, v1)[0] - v0 for t0, t1, v0, v1 in
            ((0.01, 0.03, 0.0, p["speed"]), (0.07, 0.11, p["speed"], -p["speed"]), (0.15, 0.17, -p["speed"], 0.0)))
    a = np.gradient(v, t)
    friction_along = law.along(t, [v, a])[0]

    def driving(s: float) -> float:
        return MASS * float(np.interp(s, t, a)) + float(np.interp(s, t, friction_along))

    c0 = time.process_time()
    t_exu, x_exu, v_exu, f_exu, switches = exudyn_run(law, driving, p["t_end"])
    cpu = time.process_time() - c0
    t_law, x_law, f_law = law_run(law, driving, p["t_end"])
    i_rev = int(np.argmax(x_exu))
    print(f"reversal: +-{1e3 * p['speed']:g} mm/s, reversing at {t_exu[i_rev]:.4f} s (Exudyn {cpu:.2f} CPU s, "
          f"{switches} switches); the friction force against the displacement from the reversal point")
    for dx in (0.0, -1e-6, -2.5e-6, -5e-6, -7.5e-6, -1e-5, -1.5e-5):
        j = i_rev + int(np.argmax(x_exu[i_rev:] - x_exu[i_rev] <= dx))
        k = int(np.argmax((t_law >= t_exu[i_rev]) & (x_law - x_law.max() <= dx)))
        print(f"  {1e6 * dx:+6.1f} um: Exudyn {f_exu[j]:+8.1f} N, law {f_law[k]:+8.1f} N")
    f_law_at = np.interp(t_exu, t_law, f_law)
    print(f"the friction force, Exudyn against the law at the same instant: at most "
          f"{100 * np.max(np.abs(f_exu - f_law_at)) / law.force:.2f} % of F_c; the travel at most "
          f"{1e6 * np.max(np.abs(x_exu - np.interp(t_exu, t_law, x_law))):.3f} um apart (the stepped law's force "
          f"is the step's middle, the spring-damper's the step's end: sigma_0 v h / 2 = "
          f"{50 * law.stiffness * p['speed'] * STEP / law.force:.1f} % of F_c at {1e3 * p['speed']:g} mm/s); against "
          f"the law integrated along Exudyn's own motion (CoulombFriction.along of its velocity): at most "
          f"{100 * np.max(np.abs(f_exu - law.along(t_exu, [v_exu])[0])) / law.force:.3f} % of F_c")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
