"""The tables of the fast engine's compiled loop: the state-dependent force channels (dead band,
friction, counterbalance, screw stiffness law), the sampled matrices on the fine A table, the rows
applied to every state and the signals of a run (:class:`KernelTables`, a part of
:class:`~.engine.FastMachine`)."""
from __future__ import annotations

import math

import numpy as np

from ...config.pose import Pose
from ..._util.blas_threads import one_blas_thread
from ..._util.build_lock import exclusive_entry
from ..._util.compiled import padded_rows
from .cache import derived_file, load_derived, store_derived
from .series import trig_basis, trig_derivative, zoh_sampled

__all__ = ["KernelTables"]


def step_row_halves(rows: np.ndarray, nw: int):
    """The every-step sensor rows ``rows`` (on ``x = [w, w']``) as two products on the halves of
    the state: most of them read ``w`` only (positions) or ``w'`` only (speeds), and half of a
    product over the whole state is a sum of zeros.

    Returns ``SQ`` (the first half of rows ``[0, n_q)``), ``SV`` (the second half of rows ``[v0,
    n)``), ``n_q`` (one past the last row with a position term) and ``v0`` (the first row with a
    speed term), both in whole cache lines (:func:`~feeddrive._util.compiled.line_rows`; ``SV`` is
    applied to ``x[nw:]``): row ``r`` is ``SQ[r] w`` (``r < n_q``) plus ``SV[r - v0] w'``
    (``r >= v0``), exactly the row's terms, whatever the order of the rows.
    """
    rows = np.asarray(rows, float)
    q = np.flatnonzero(np.any(rows[:, :nw] != 0.0, axis=1))
    v = np.flatnonzero(np.any(rows[:, nw:2 * nw] != 0.0, axis=1))
    n_q = int(q[-1]) + 1 if q.size else 0
    v0 = int(v[0]) if v.size else len(rows)
    return padded_rows(rows[:n_q, :nw]), padded_rows(rows[v0:, nw:2 * nw]), n_q, v0


class KernelTables:
    """The compiled loop's inputs of an identified machine (the methods of
    :class:`~.engine.FastMachine` that build them; the fields they read are the machine's)."""

    def _channels(self, backlash: bool):
        """Rows, offsets, kinds and parameters of the state-dependent force channels."""
        from .kernel import CHANNEL_DEAD_BAND, CHANNEL_FRICTION, CHANNEL_STIFFNESS

        c, o, s, m = self.coef, self.outputs, self.settings, self.machine
        rows, offs, kinds, pars, names = [], [], [], [], []

        def add(output: str, kind: int, par, name: str) -> None:
            """A channel along the identified sensor row ``output``."""
            i = o.index(output)
            rows.append(c["Cq0"][i])
            offs.append(c["y_off"][i])
            kinds.append(kind)
            pars.append(list(par))
            names.append(name)

        aa = m.a_axis
        if backlash and aa.backlash > 0:
            for side in ("left", "right"):
                drives = [n for n in m.axis_drives("A") if m.drives[n].location == side]
                for n in drives:
                    add(f"mesh:{n}", CHANNEL_DEAD_BAND,
                        (aa.gear_stiffness / len(drives), aa.gear_damping / len(drives), 0.5 * aa.backlash, 0.0),
                        f"dead_band:{n}")
        y_drives = m.axis_drives("Y")
        guides, bearings = self.friction_elements()
        if guides.active:  # half on each guide column, as on the Exudyn machine
            guide = guides.scaled(0.5)
            for side in ("left", "right"):
                add(f"column:{side}", CHANNEL_FRICTION, (*guide.kernel_parameters()[1:], 0.0), f"guide:{side}")
        if s.weight_compensation:  # at the nuts, shared by the Y drives: a constant force, no friction
            for n in y_drives:
                add(f"scale:{n}", CHANNEL_FRICTION, (0.0, 0.0, 0.0, s.weight_compensation / len(y_drives)),
                    f"counterbalance:{n}")
        if self._law() is not None:
            for n in y_drives:
                add(f"screw:{n}", CHANNEL_STIFFNESS, (float(m.y_axis.screw_stiffness_at(self.y_ref)), 0.0, 0.0, 0.0),
                    f"screw_law:{n}")
        if bearings.active:
            bearing = bearings.scaled(0.5)
            for side in ("left", "right"):
                add(f"encoder:{side}", CHANNEL_FRICTION, (*bearing.kernel_parameters()[1:], 0.0), f"bearing:{side}")
        nw = len(self.names)
        return (np.array(rows, float).reshape(len(rows), nw), np.array(offs, float),
                np.array(kinds, np.int64), np.array(pars, float).reshape(len(rows), 4), tuple(names))

    def kernel_tables(self, backlash: bool | None = None) -> dict:
        """The arrays of the compiled loop (:mod:`.kernel`); built once per channel set."""
        s = self.settings
        backlash = s.backlash if backlash is None else bool(backlash)
        if self._tables is not None and self._tables["backlash"] == backlash \
                and self._tables["screw_stiffness"] == s.screw_stiffness \
                and self._tables["rigid_quadratic"] == s.rigid_quadratic:
            return self._tables
        CH_row, CH_off, CH_kind, CH_par, ch_names = self._channels(backlash)
        h = self.machine.sampling.current_cycle / s.substeps
        nodes = self._table_nodes()
        nw = len(self.names)
        PHI = np.empty((len(nodes), 2 * nw, 2 * nw))
        GU = np.empty((len(nodes), 2 * nw, len(self.inputs)))
        GQ = np.empty((len(nodes), 2 * nw, nw))
        min_mass = np.full(len(CH_row), np.inf)  # per channel: the smallest effective mass along it
        # a second process that needs the same tables waits for this one's entry
        with exclusive_entry(derived_file(self, "tables"), lambda: load_derived(self, "tables")) as cached, \
                one_blas_thread():   # matrices of a few hundred rows (feeddrive._util.blas_threads)
            for i, a in enumerate(nodes):
                M, K, D, B = self._matrices(a)
                if cached is None:
                    PHI[i], GU[i], GQ[i] = zoh_sampled(M, K, D, B, h)
                if len(CH_row):
                    Mi = np.linalg.inv(M)
                    min_mass = np.minimum(min_mass, 1.0 / np.einsum("jw,wv,jv->j", CH_row, Mi, CH_row))
            if cached is None:
                store_derived(self, "tables", {"PHI": PHI, "GU": GU, "GQ": GQ})
        if cached is not None:
            PHI, GU, GQ = cached["PHI"], cached["GU"], cached["GQ"]
        GF = (np.ascontiguousarray(np.einsum("nxw,jw->nxj", GQ, CH_row)) if len(CH_row)
              else np.zeros((len(nodes), 2 * nw, 0)))
        from .kernel import CHANNEL_FRICTION, CHANNEL_STIFFNESS

        law_y, law_k = self._stiffness_law()
        for j in range(len(CH_row)):
            if CH_kind[j] == CHANNEL_STIFFNESS:
                dk = float(np.max(np.abs(law_k - CH_par[j, 0])))
                if dk * h * h / min_mass[j] > 0.05:
                    raise ValueError(f"{ch_names[j]}: the stiffness law departs by {dk:.3g} N/m from the identified "
                                     f"stiffness, too much for the explicit treatment at step {h:.3g} s")
            if CH_kind[j] == CHANNEL_FRICTION and CH_par[j, 0] > 0:
                # the bristle spring-damper, explicit (symplectic): (omega h)^2 and the damper's
                # d h / m against the smallest effective mass along the channel, well inside
                # their stability limits 4 and 2
                k, d = CH_par[j, 1], CH_par[j, 2]
                if k * h * h / min_mass[j] > 0.25 or d * h / min_mass[j] > 0.5:
                    raise ValueError(f"{ch_names[j]}: the friction's bristle (stiffness {k:.3g}, damping "
                                     f"{CH_par[j, 2]:.3g}) is too stiff for the explicit treatment at step {h:.3g} s "
                                     f"(effective mass {min_mass[j]:.3g}); raise the pre-sliding range or the "
                                     "substeps")
        c = self.coef
        i_y = self.names.index("slide:y")
        self._tables = {
            "backlash": backlash, "screw_stiffness": s.screw_stiffness, "rigid_quadratic": s.rigid_quadratic,
            "H": s.harmonics,
            "periodic": self.a_range is None, "a0": float(nodes[0]), "da": float(nodes[1] - nodes[0]),
            "n_nodes": len(nodes), "y_ref": self.y_ref, "update_every": s.update_every,
            "PHI": np.ascontiguousarray(PHI), "GU": np.ascontiguousarray(GU), "GF": np.ascontiguousarray(GF),
            "GQ": np.ascontiguousarray(GQ), "E_c": np.ascontiguousarray(c["E"]),
            "U0_c": np.ascontiguousarray(c["u0"]),
            "MP_c": np.ascontiguousarray(0.5 * (c["M"] + c["M"].transpose(0, 2, 1))),
            "r_y": self.rigid_y.copy(), "r_a": self.rigid_a.copy(), "P_pose": np.ascontiguousarray(c["P_pose"]),
            "p_off": c["p_off"].copy(), "CH_row": np.ascontiguousarray(CH_row), "CH_off": CH_off, "CH_kind": CH_kind,
            "CH_par": np.ascontiguousarray(CH_par), "LAW_Y": law_y, "LAW_K": law_k, "channel_names": ch_names,
            "coriolis": s.coriolis, "QV_c": np.ascontiguousarray(self.rigid_quadratic_correction(s.rigid_quadratic)),
            "i_bridge": int(np.argmax(self.rigid_a)), "i_slide_y": i_y, "step": h}
        return self._tables

    def rigid_quadratic_correction(self, on: bool = True) -> np.ndarray:
        """The series (2H+1, 2, n_w) of the velocity-quadratic generalised forces of the axes'
        rigid motions that the forces of ``M(A)`` (:mod:`.kernel`, ``h``) do not hold: per unit A
        rate squared (``[:, 0]``) and per unit A rate times unit Y rate (``[:, 1]``), the identified
        forces of the Exudyn machine (``Q_AA``, ``Q_AY``, :mod:`.quadratic`) less the same
        velocities' ``-h``. ``M(A)`` holds the mass matrix's change with A only, not with the
        deformation: so it misses the centrifugal load of the turning bridge on its deformation
        (``-1/2 dM_AA/dq A'^2``) and holds a force on the bridge's modes of a Y rate with an A rate
        (``dM_qY/dA A' Y'``) without the term that cancels it in the kinetic energy
        (``-dM_AY/dq A' Y'``). Zero if not ``on``."""
        c = self.coef
        nb, nw = c["M"].shape[0], len(self.names)
        out = np.zeros((nb, 2, nw))
        if not on:
            return out
        dM = trig_derivative(0.5 * (c["M"] + c["M"].transpose(0, 2, 1)))
        ra, ry = self.rigid_a, self.rigid_y
        ib = int(np.argmax(ra))
        for b in range(nb):
            # -h of w' = r_A A' + r_Y Y' (kernel): M' w' A' less 1/2 e_A w'^T M' w', per A'^2 and A' Y'
            h_aa = -dM[b] @ ra
            h_aa[ib] += 0.5 * ra @ dM[b] @ ra
            h_ay = -dM[b] @ ry
            h_ay[ib] += ra @ dM[b] @ ry
            out[b, 0] = c["Q_AA"][b] - h_aa
            out[b, 1] = c["Q_AY"][b] - h_ay
        return out

    def _stiffness_law(self):
        """The screw stiffness law as arrays (Y m ascending, k N/m); the identified constant without one."""
        law = self._law()
        if law is None:
            return np.array([0.0]), np.array([float(self.machine.y_axis.screw_stiffness_at(self.y_ref))])
        arr = np.asarray(law, float).reshape(-1, 2)
        if len(arr) < 1 or np.any(np.diff(arr[:, 0]) <= 0) or np.any(arr[:, 1] <= 0):
            raise ValueError(f"screw_stiffness: expected ((Y, k), ...) with Y ascending and k > 0, got {law!r}")
        return np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1])

    def _law(self):
        """The stiffness law in use: the setting, else the machine's (None: a constant screw)."""
        if self.settings.screw_stiffness is not None:
            return self.settings.screw_stiffness
        ya = self.machine.y_axis
        if not ya.stiffness_varies:
            return None
        lo, hi = self.y_range[0] - self.settings.y_margin, self.y_range[1] + self.settings.y_margin
        if ya.travel:
            lo, hi = max(lo, ya.travel[0]), min(hi, ya.travel[1])
        y = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / 0.025)) + 1))
        return tuple(zip(y.tolist(), np.atleast_1d(ya.screw_stiffness_at(y)).tolist()))

    def screw_stiffness_at(self, y: float) -> float:
        """Screw stiffness of the law at nut position ``y`` (m), N/m."""
        ly, lk = self._stiffness_law()
        return float(np.interp(y, ly, lk))

    def stiffness_change(self, y: float) -> np.ndarray:
        """The change of the stiffness matrix (in ``w``, N/m and N m/rad) from the identified screws
        to the stiffness law at nut position ``y`` (m): ``sum_j (k(y) - k_id) c_j^T c_j`` over the
        screw channels ``s_j = c_j w`` (the loop's force ``-(k(y) - k_id) s_j``, :mod:`.kernel`)."""
        from .kernel import CHANNEL_STIFFNESS

        CH_row, _, CH_kind, CH_par, _ = self._channels(self.settings.backlash)
        k = self.screw_stiffness_at(float(y))
        nw = len(self.names)
        out = np.zeros((nw, nw))
        for j in np.flatnonzero(CH_kind == CHANNEL_STIFFNESS):
            out += (k - float(CH_par[j, 0])) * np.outer(CH_row[j], CH_row[j])
        return out

    def kernel_rows(self, names, backlash: bool | None = None):
        """The rows the compiled loop applies to the states ``x = [w, w']`` of a run with the bank
        drives ``names`` (bank order), a :class:`~.kernel.FastRows`: ``S`` with offsets ``s_off``,
        each row once in its block -- every step: pose Y, pose A, the channels' positions (indices
        ``i_chp``) and speeds (``i_chv``), the bank's motor speeds; at the position ticks: the
        bank's motor angles and load positions (``i_meas``: [motor angles, motor speeds, load
        positions] into the first two blocks); at the output samples: the sensors stored (every
        output but the workpiece point, from ``i_store``) and the workpiece point's rows ``(b, j)``
        (basis function ``b`` of the series, workpiece-point output ``j``, from ``i_dep``), with
        ``D_E`` those rows applied to the equilibrium (on each term of the series of ``E``, on
        ``r_A``, on ``r_Y``), ``Y0_c`` its equilibrium series and ``rho_dep`` its windings ([A, Y]).
        :meth:`names_out` names the stored signals."""
        t = self.kernel_tables(backlash)
        key = tuple(names)
        cache = t.setdefault("rows", {})  # with the tables: rebuilt with them
        if key not in cache:
            cache[key] = self._kernel_rows(t, key)
        return cache[key]

    def _stored_outputs(self):
        """Indices of the outputs stored per sample (all but the workpiece point and what follows
        from it) and of the workpiece point's outputs."""
        o = self.outputs
        dep = [i for i, nm in enumerate(o) if nm.startswith("wcp")]
        derived = {f"tcp_wcp:{ax}" for ax in "xyz"}  # from the workpiece point (_signals)
        return [i for i, nm in enumerate(o) if i not in dep and nm not in derived], dep

    def names_out(self) -> tuple:
        """The signal of every row of the loop's outputs (:func:`~.kernel.run_fast_loop`)."""
        stored, dep = self._stored_outputs()
        return ("pose:Y", "pose:A") + tuple(self.outputs[i] for i in stored) + tuple(self.outputs[i] for i in dep)

    def _kernel_rows(self, t, names):
        from .kernel import FastRows

        c = self.coef
        nw = len(self.names)
        stored, dep = self._stored_outputs()
        z = np.zeros(nw)
        R = [np.concatenate([c["P_pose"][0], z]), np.concatenate([c["P_pose"][1], z])]
        off = [float(c["p_off"][0]), float(c["p_off"][1])]

        def index(row, offset, since=0):
            for q in range(since, len(R)):
                if off[q] == offset and np.array_equal(R[q], row):
                    return q
            R.append(row)
            off.append(offset)
            return len(R) - 1

        i_chp = [index(np.concatenate([t["CH_row"][j], z]), float(t["CH_off"][j])) for j in range(len(t["CH_row"]))]
        i_chv = [index(np.concatenate([z, t["CH_row"][j]]), 0.0) for j in range(len(t["CH_row"]))]
        Cm, ym_off = self._measurement_rows(names)
        nb = len(names)
        i_meas = [0] * (3 * nb)
        for r in range(nb, 2 * nb):   # the motor speeds: every cycle
            i_meas[r] = index(Cm[r], float(ym_off[r]))
        n_step = len(R)
        for r in list(range(nb)) + list(range(2 * nb, 3 * nb)):   # angles, load positions: position ticks
            i_meas[r] = index(Cm[r], float(ym_off[r]))
        n_tick = len(R)
        for i in stored:
            R.append(np.concatenate([c["Cq0"][i], c["Cv0"][i]]))
            off.append(float(c["y_off"][i]))
        nbasis = 2 * self.settings.harmonics + 1
        D = np.vstack([np.hstack([c["C_q"][b][dep], c["C_v"][b][dep]]) for b in range(nbasis)])
        i_dep = len(R)
        Dq = D[:, :nw]
        D_E = np.vstack([c["E"] @ Dq.T, Dq @ self.rigid_a, Dq @ self.rigid_y])  # D on [E(p); 0]: series, r_A, r_Y
        rows = np.vstack([np.array(R, float), D])
        S = padded_rows(rows)   # in whole cache lines: the loop pads the state with 0 to them
        SQ, SV, n_q, v0 = step_row_halves(rows[:n_step], nw)
        return FastRows(S=S, SQ=SQ, SV=SV, n_q=n_q, v0=v0,
                        s_off=np.concatenate([off, np.zeros(len(D))]), n_step=n_step, n_tick=n_tick,
                        i_store=n_tick, i_dep=i_dep, i_chp=np.array(i_chp, np.int64), i_chv=np.array(i_chv, np.int64),
                        i_meas=np.array(i_meas, np.int64), D_E=np.ascontiguousarray(D_E),
                        Y0_c=np.ascontiguousarray(c["y0"][:, dep]),
                        rho_dep=np.ascontiguousarray(np.vstack([c["rho_a"][dep], c["rho_y"][dep]])))

    def fast_tables(self, backlash: bool | None = None, y_lo: float = -np.inf, y_hi: float = np.inf,
                    a_lo: float = -np.inf, a_hi: float = np.inf):
        """The plant tables of a run (:class:`~.kernel.FastTables`) in the domain ``y_lo..y_hi``
        (m), ``a_lo..a_hi`` (rad; used on a bounded A range only)."""
        from .kernel import FastTables

        t = self.kernel_tables(backlash)
        return FastTables(H=int(t["H"]), periodic=bool(t["periodic"]), a0=float(t["a0"]), da=float(t["da"]),
                          n_nodes=int(t["n_nodes"]), y_lo=float(y_lo), y_hi=float(y_hi), a_lo=float(a_lo),
                          a_hi=float(a_hi), y_ref=float(t["y_ref"]), update_every=int(t["update_every"]),
                          PHI=t["PHI"], GU=t["GU"], GF=t["GF"], GQ=t["GQ"], E_c=t["E_c"], U0_c=t["U0_c"],
                          MPR=self._mass_series_rows(t), r_y=t["r_y"], r_a=t["r_a"],
                          CH_kind=t["CH_kind"], CH_par=t["CH_par"], LAW_Y=t["LAW_Y"], LAW_K=t["LAW_K"],
                          coriolis=bool(t["coriolis"]), QV_c=t["QV_c"], i_bridge=int(t["i_bridge"]),
                          i_slide_y=int(t["i_slide_y"]))

    @staticmethod
    def _mass_series_rows(t):
        """The mass matrix's series but its constant term, rows ``(b, r)``, padded to whole cache
        lines (:func:`~feeddrive._util.compiled.line_rows`; built once with the tables)."""
        if "MPR" not in t:
            MP = t["MP_c"]
            t["MPR"] = padded_rows(MP[1:].reshape(-1, MP.shape[2]))
        return t["MPR"]

    def _kernel_signals(self, OUT, start: Pose) -> dict:
        """The signals of the loop's outputs ``OUT`` (a row per stored signal), as :meth:`_signals`."""
        out = {nm: OUT[i] for i, nm in enumerate(self.names_out())}
        tcp = self.tool_point(start)
        for k, ax in enumerate("xyz"):
            out[f"tcp_wcp:{ax}"] = out[f"wcp:{ax}"] - tcp[k]
        return {nm: out[nm] for nm in self.outputs + ("tcp_wcp:x", "tcp_wcp:y", "tcp_wcp:z", "pose:Y", "pose:A")
                if nm in out}

    def _measurement_rows(self, names):
        """Rows on ``x = [w, w']`` and offsets of ``[motor angles, motor speeds, load positions]`` of
        the drives ``names`` (bank order), as the bank reads them."""
        c, o, m = self.coef, self.outputs, self.machine
        sensors = ([f"motor_angle:{n}" for n in names] + [f"motor_speed:{n}" for n in names]
                   + [f"scale:{n}" if m.drives[n].axis == "Y" else f"encoder:{m.drives[n].location}" for n in names])
        idx = [o.index(nm) for nm in sensors]
        return np.ascontiguousarray(np.hstack([c["Cq0"][idx], c["Cv0"][idx]])), c["y_off"][idx].copy()

    def _signals(self, X: np.ndarray, start: Pose) -> dict:
        """Sensor signals of the states ``X`` (n, 2 n_w): pose-independent rows directly, the
        workpiece point with the pose-dependent rows about the equilibrium of the pose."""
        c = self.coef
        nw = len(self.names)
        o = self.outputs
        dep = [i for i, nm in enumerate(o) if nm.startswith("wcp")]
        H = self.settings.harmonics
        nb = 2 * H + 1
        # one product for every row: the constant rows, the pose rows, and per basis function of
        # the series the pose-dependent rows of the workpiece point (on w and on w')
        Cq_dep = c["C_q"][:, dep].reshape(nb * len(dep), nw)
        Cv_dep = c["C_v"][:, dep].reshape(nb * len(dep), nw)
        rows = np.vstack([np.hstack([c["Cq0"], c["Cv0"]]), np.hstack([c["P_pose"], np.zeros_like(c["P_pose"])]),
                          np.hstack([Cq_dep, Cv_dep])])
        Z = X @ rows.T
        n_y = len(o)
        const = Z[:, :n_y] + c["y_off"]
        Y = Z[:, n_y] + c["p_off"][0]
        A = Z[:, n_y + 1] + c["p_off"][1]
        bas = trig_basis(A, H)
        # the rows applied to the equilibrium E(p) of each sample, without forming E
        dY = Y - self.y_ref
        E_rows = (np.einsum("sb,bw,jw->sj", bas, c["E"], Cq_dep, optimize=True)
                  + np.outer(A, Cq_dep @ self.rigid_a) + np.outer(dY, Cq_dep @ self.rigid_y))
        G = (Z[:, n_y + 2:] - E_rows).reshape(len(A), nb, len(dep))
        out = {nm: const[:, i] for i, nm in enumerate(o)}
        for k, i in enumerate(dep):
            y = bas @ c["y0"][:, i] + c["rho_a"][i] * A + c["rho_y"][i] * dY
            out[o[i]] = y + np.einsum("sb,sb->s", bas, G[:, :, k])
        tcp = self.tool_point(start)
        for k, ax in enumerate("xyz"):
            out[f"tcp_wcp:{ax}"] = out[f"wcp:{ax}"] - tcp[k]
        out["pose:Y"], out["pose:A"] = Y, A
        return out
