"""The closed loop of a batch in one compiled kernel: a block of steps of every row per call.

Where the kernels are on (:mod:`hover_afsmc.core.kernels`) and every controller of a batch
is a built-in one (AFSMC, LQR, LQI, behind the hardware rig's output stage or not), the
engine runs the batch here instead of one Python step at a time: the sensors, the
controller law (the AFSMC's is :func:`~hover_afsmc.core.controllers.afsmc.afsmc_row`, the
body of its own kernel), the allocation (19) and the limit (13), the output stage, the
computation delay, the actuators, the input limit, the faults (18), the RK4 step of
:func:`~hover_afsmc.core.plant._step_one`, the yaw bearing and the divergence bounds, in
the order of :class:`~hover_afsmc.core.stepper.LoopStepper` and
:meth:`Controller.compute <hover_afsmc.core.controllers.base.Controller.compute>`.

Its set-up is theirs: :class:`FusedLoop` reads the constants and the initial state off a
:class:`LoopStepper` and the batch's controllers, freshly reset, so what a row starts from
is what the step-by-step path starts from.  The NumPy path of those classes stays the
reference: a batch agrees with it to rounding (``test/test_fused.py``); the matrix
products, which NumPy leaves to BLAS, are summed here in index order.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.controllers import LoopController, VoltOutput
from hover_afsmc.core.controllers.afsmc import afsmc_row, AfsmcController
from hover_afsmc.core.controllers.base import allocate_row
from hover_afsmc.core.controllers.lqi import LqiController
from hover_afsmc.core.controllers.lqr import LqrController
from hover_afsmc.core.faults import FaultModel
from hover_afsmc.core.kernels import compiled, ENABLED as KERNELS
from hover_afsmc.core.plant import _step_one
from hover_afsmc.core.rig import NOISE_BLOCK
from hover_afsmc.core.stepper import beyond_bounds, LoopStepper

#: Arrays of floats (shapes in the docstrings).
_Floats = npt.NDArray[np.float64]

#: Steps per kernel call: a quarter of a noise block (each call reads within one block of
#: draws), so that a batch's block of outputs stays in the cache for the metrics.
BLOCK: int = NOISE_BLOCK // 4

#: The controller laws the kernel has, by class (exactly: a subclass may change the law).
KINDS: Dict[type, int] = {AfsmcController: 0, LqrController: 1, LqiController: 2}


def supported(controllers: Sequence[Tuple[LoopController, int]]) -> bool:
    """Tell whether the kernel runs these controllers (the kernels on, built-ins only)."""
    if not KERNELS:
        return False
    sizes = set()
    for ctrl, _ in controllers:
        inner = ctrl.controller if isinstance(ctrl, VoltOutput) else ctrl
        if type(inner) not in KINDS or inner.segments is not None:
            return False
        if isinstance(inner, AfsmcController):
            sizes.add(len(inner.params.centers))
    return len(sizes) <= 1


@compiled
def _run_block(k0: int, steps: int, dt: float, ref: _Floats,
               pp: _Floats, signed: bool, sat_active: bool, yaw_on: bool, fm: _Floats,
               x: _Floats, f_prev: _Floats, div: npt.NDArray[np.int64],
               hw: bool, delay: bool, held: _Floats, noise: _Floats, has_noise: bool,
               sens: _Floats, fb: _Floats, fa: _Floats, hist_th: _Floats, hist_rt: _Floats,
               started: npt.NDArray[np.int64], ap: _Floats, ai: npt.NDArray[np.int64],
               scale: _Floats, volts: _Floats, speed: _Floats, current: _Floats,
               kind: npt.NDArray[np.int64], acfg: _Floats, centers: _Floats, theta: _Floats,
               s_prev: _Floats, sdot: _Floats, has_prev: npt.NDArray[np.int64],
               gain: _Floats, gain_int: _Floats, integral: _Floats, cp: _Floats,
               nu_max: _Floats, excess: _Floats, l_inv: _Floats,
               out_x: _Floats, out_u: _Floats, out_f: _Floats, out_y: _Floats) -> None:
    """Run steps k0 .. k0 + steps - 1 of every row; the state arrays are updated in place.

    ref (B, steps, 3) y_d per step (rad).  The plant per row: pp (B, 16) = [K_p, the 11
    coefficients of (17), the input limit's low and high (N), the yaw bearing's decay and
    stop]; fm (B, 4, 8) the fault state [pending mode, lambda, stuck force, onset, mode,
    lambda, held force, onset] (:class:`FaultModel`'s arrays).  The hardware rig: held (B, 4)
    the delayed command; sens [angle step, 3 encoder offsets,
    has offset]; fb, fa the rate filter; hist_th, hist_rt (B, 3, n) its past; ap, ai the
    actuators' constants (:meth:`FusedLoop.__init__`), volts, speed, current (B, 4) their
    state; noise (B, steps, 3) (rad).  The controllers per row: kind (:data:`KINDS`), the
    AFSMC's constants and state,
    the LQR's or LQI's gains and integral, cp (B, 6) = [limit active, one-sided, volt
    output, K_f, bias, LQI anti-windup], nu_max (B, 3), excess (B, 3), l_inv (B, 4, 3).
    Out: out_x, out_y (B, steps, 6) the state and what the sensors gave, out_u, out_f
    (B, steps, 4) the command and the applied forces.
    """
    b = x.shape[0]
    m = centers.shape[1]
    mu = np.empty((2, m))
    err = np.empty(6)
    dx = np.empty(6)
    nu = np.empty(3)
    step = np.empty(3)
    push = np.empty(3)
    u = np.empty(4)
    f = np.empty(4)
    y = np.empty(6)
    nb, na = fb.shape[0] - 1, fa.shape[0] - 1
    for i in range(b):
        kp = pp[i, 0]
        coef = (pp[i, 1], pp[i, 2], pp[i, 3], pp[i, 4], pp[i, 5], pp[i, 6], pp[i, 7],
                pp[i, 8], pp[i, 9], pp[i, 10], pp[i, 11])
        low, high, yaw_decay, yaw_stop = pp[i, 12], pp[i, 13], pp[i, 14], pp[i, 15]
        for j in range(steps):
            k = k0 + j
            # The sensors (Sensors.measure): encoder angles, the rate filter.
            if hw:
                for a in range(3):
                    ang = x[i, 2 * a]
                    if has_noise:
                        ang = ang + noise[i, j, a]
                    if sens[0] > 0.0:
                        if sens[4] > 0.0:
                            ang = np.rint(ang / sens[0] + sens[1 + a]) * sens[0]
                        else:
                            ang = np.rint(ang / sens[0]) * sens[0]
                    if started[i] == 0:
                        for q in range(nb):
                            hist_th[i, a, q] = ang
                        for q in range(na):
                            hist_rt[i, a, q] = 0.0
                    rate = fb[0] * ang
                    for q in range(nb):
                        rate += hist_th[i, a, q] * fb[q + 1]
                    back = 0.0
                    for q in range(na):
                        back += hist_rt[i, a, q] * fa[q + 1]
                    rate = rate - back
                    for q in range(nb - 1, 0, -1):
                        hist_th[i, a, q] = hist_th[i, a, q - 1]
                    if nb:
                        hist_th[i, a, 0] = ang
                    for q in range(na - 1, 0, -1):
                        hist_rt[i, a, q] = hist_rt[i, a, q - 1]
                    if na:
                        hist_rt[i, a, 0] = rate
                    y[2 * a] = ang
                    y[2 * a + 1] = rate
                started[i] = 1
            else:
                for a in range(6):
                    y[a] = x[i, a]
            for a in range(6):
                out_x[i, j, a] = x[i, a]
                out_y[i, j, a] = y[a]
            # The controller (Controller.compute): the law, (19), (13), the output stage.
            for a in range(3):
                err[a] = ref[i, j, a] - y[2 * a]
                err[3 + a] = 0.0 - y[2 * a + 1]
                dx[2 * a] = err[a]
                dx[2 * a + 1] = err[3 + a]
            if kind[i] == 0:
                afsmc_row(err, s_prev[i], sdot[i], theta[i], excess[i], acfg[i], centers[i],
                          has_prev[i] > 0, mu, nu)
                has_prev[i] = 1
            else:
                if kind[i] == 2:
                    for a in range(3):
                        step[a] = dt * dx[2 * a]
                    if cp[i, 5] > 0.0:
                        for a in range(3):
                            acc = 0.0
                            for q in range(3):
                                acc += step[q] * gain_int[i, a, q]
                            push[a] = acc
                        for a in range(3):
                            if push[a] * excess[i, a] > 0.0:
                                step[a] = 0.0
                    for a in range(3):
                        integral[i, a] = integral[i, a] + step[a]
                for a in range(3):
                    acc = 0.0
                    for q in range(6):
                        acc += dx[q] * gain[i, a, q]
                    if kind[i] == 2:
                        part = 0.0
                        for q in range(3):
                            part += integral[i, q] * gain_int[i, a, q]
                        acc = part + acc
                    nu[a] = acc
            allocate_row(nu, l_inv[i], cp[i, 0] > 0.0, cp[i, 1] > 0.0, nu_max[i], excess[i],
                         u)
            if cp[i, 2] > 0.0:
                for r in range(4):
                    u[r] = u[r] / cp[i, 3]
                    if cp[i, 4] != 0.0:
                        u[r] = u[r] + cp[i, 4]
            for r in range(4):
                out_u[i, j, r] = u[r]
            # The plant side (LoopStepper._applied): delay, actuators, (13), (18).
            for r in range(4):
                cmd = u[r]
                if delay:
                    cmd, held[i, r] = held[i, r], cmd
                if hw:
                    v = min(max(cmd, -ap[0]), ap[0])
                    if ai[0] > 0:       # electrical (14): Actuators._spin
                        w = speed[i, r]
                        cur = current[i, r]
                        for _ in range(ai[1]):
                            s = np.sign(w)
                            if s == 0.0:
                                s = np.sign(v) * (1.0 if ap[6] * abs(v) > ap[11] else 0.0)
                            load = ap[8] * w * abs(w) + ap[11] * s
                            target = (v - load / ap[6]) / ap[12]
                            cur = (v - ap[12] * w) / ap[13]
                            nxt = target + (w - target) * ap[9]
                            if ap[14] > 0.0:
                                at_limit = abs(cur) > ap[14]
                                cur = min(max(cur, -ap[14]), ap[14])
                                if at_limit:
                                    nxt = w + ap[10] * (ap[12] * cur - load)
                            w = nxt if nxt * s > 0.0 else 0.0
                        speed[i, r] = w
                        current[i, r] = cur
                        if ai[2] > 0:       # ThrustMap.force_of_speed, linear
                            mag = abs(w)
                            cmd = ap[2] * (np.sign(w) * (ap[3] * mag + (ap[8] * mag * mag)
                                                         / ap[6]
                                                         + (ap[4] if mag > 0.0 else 0.0)))
                        else:
                            cmd = ap[5] * w * abs(w)
                    else:
                        if ap[1] != 0.0:
                            volts[i, r] = ap[1] * volts[i, r] + ap[15] * v
                        else:
                            volts[i, r] = v
                        v = volts[i, r]
                        if ai[2] > 0:       # ThrustMap.force, linear
                            cmd = ap[2] * v
                        else:
                            c = ap[6] * max(abs(v) - ap[4], 0.0)
                            root = np.sqrt(ap[16] + 4.0 * ap[8] * c)
                            w = np.sign(v) * 2.0 * c / (ap[7] + root)
                            cmd = ap[5] * w * abs(w)
                    if ai[3] > 0:
                        cmd = cmd * scale[r]
                if sat_active:
                    cmd = min(max(cmd, low), high)
                f[r] = cmd
            t = k * dt
            for r in range(4):
                if fm[i, r, 3] <= t + dt * 1e-6:
                    hold = f_prev[i, r] if np.isnan(fm[i, r, 2]) else fm[i, r, 2]
                    fm[i, r, 4] = fm[i, r, 0]
                    fm[i, r, 5] = fm[i, r, 1]
                    fm[i, r, 6] = hold
                    fm[i, r, 7] = fm[i, r, 3]
                    fm[i, r, 3] = np.inf
                if fm[i, r, 4] == 1.0:
                    f[r] = fm[i, r, 5] * f[r]
                elif fm[i, r, 4] == 2.0:
                    f[r] = fm[i, r, 6]
                out_f[i, j, r] = f[r]
            # RK4 (_step_one), the bearing, the bounds.
            nxt6 = _step_one(x[i], f, kp, coef, signed, dt)   # type: ignore[arg-type]
            r5 = nxt6[5]
            if yaw_on:
                r5 = r5 * yaw_decay
                r5 = np.sign(r5) * max(abs(r5) - yaw_stop, 0.0)
            bad = beyond_bounds(nxt6[0], nxt6[1], nxt6[2], nxt6[3], nxt6[4], r5)
            if bad and div[i] < 0:
                div[i] = k
            for a in range(6):
                x[i, a] = 0.0 if bad else (r5 if a == 5 else nxt6[a])
            for r in range(4):
                f_prev[i, r] = f[r]


class FusedLoop:
    """A batch's loop for :func:`_run_block`: the stepper's and the controllers' arrays.

    Parameters
    ----------
    loop : LoopStepper
        The batch's plant side, freshly made (its state, faults, rig stages).
    controllers : sequence of (controller, int)
        The batch's controllers in row order with their row counts, each reset to its
        rows (:func:`supported`).

    """

    def __init__(self, loop: LoopStepper,
                 controllers: Sequence[Tuple[LoopController, int]]) -> None:
        b = loop.x.shape[0]
        self.dt = loop.dt
        plant = loop.plant
        kp, coef = plant.row_constants(b)
        lim = plant.limit
        yaw = loop._yaw if loop._yaw is not None else (1.0, 0.0)
        self.pp = np.ascontiguousarray(np.column_stack([
            kp, coef, np.broadcast_to(np.ravel(lim.low), (b,)),
            np.broadcast_to(np.ravel(lim.high), (b,)), np.broadcast_to(yaw[0], (b,)),
            np.broadcast_to(yaw[1], (b,))]), dtype=float)
        self.signed = bool(plant.params.signed_drag)
        self.sat_active = bool(lim.active)
        self.yaw_on = loop._yaw is not None
        self.fm = _fault_arrays(loop.faults, b)
        self.x = np.array(loop.x, dtype=float)
        self.f_prev = np.array(loop.f_prev, dtype=float)
        self.div = np.full(b, -1, dtype=np.int64)
        self._hardware(loop, b)
        self._controllers(controllers, b)

    def _hardware(self, loop: LoopStepper, b: int) -> None:
        """Read the rig's stages (sensors, delay, actuators) off the stepper."""
        self.hw = loop.rig.hardware
        self.delay = loop._held is not None
        self.held = (np.array(loop._held, dtype=float) if loop._held is not None
                     else np.zeros((b, 4)))
        sen, act = loop.sensors, loop.actuators
        self.noise = sen.noise if sen is not None else None
        self.sens = np.zeros(5)
        self.fb, self.fa = np.ones(1), np.ones(1)
        if sen is not None:
            self.sens[0] = sen.q
            if sen.offset is not None:
                self.sens[1:4], self.sens[4] = sen.offset, 1.0
            self.fb, self.fa = np.array(sen.b, dtype=float), np.array(sen.a, dtype=float)
        self.hist_th = np.zeros((b, 3, len(self.fb) - 1))
        self.hist_rt = np.zeros((b, 3, len(self.fa) - 1))
        self.started = np.zeros(b, dtype=np.int64)
        self.ap = np.zeros(17)
        self.ai = np.zeros(4, dtype=np.int64)
        self.scale = np.ones(4)
        self.volts, self.speed, self.current = (np.zeros((b, 4)) for _ in range(3))
        if act is None:
            return
        m, rig = act.map, act.rig
        self.ap[:] = [act.limit, act.a, m.k_f, m.k_m, m.dead, m.k_t, m.gain, m.damping,
                      m.drag, act.decay, act.ramp, act.static, rig.motor_constant,
                      rig.motor_resistance, rig.current_limit, 1.0 - act.a, m.damping ** 2]
        self.ai[:] = [int(act.electrical), act.substeps, int(m.linear),
                      int(act.scale is not None)]
        if act.scale is not None:
            self.scale = np.array(act.scale, dtype=float)
        self.volts = np.array(act.volts, dtype=float)
        self.speed = np.array(act.speed, dtype=float)
        self.current = np.array(act.current, dtype=float)

    def _controllers(self, controllers: Sequence[Tuple[LoopController, int]], b: int
                     ) -> None:
        """Read each row's law, gains, allocation and limit off its controller."""
        rows: List[Any] = []
        for ctrl, n in controllers:
            rows += [ctrl] * n
        inner: List[Any] = [c.controller if isinstance(c, VoltOutput) else c for c in rows]
        m = max([len(c.params.centers) for c in inner if isinstance(c, AfsmcController)],
                default=1)
        self.kind = np.array([KINDS[type(c)] for c in inner], dtype=np.int64)
        self.acfg = np.zeros((b, 26))
        self.centers = np.zeros((b, m))
        self.gain = np.zeros((b, 3, 6))
        self.gain_int = np.zeros((b, 3, 3))
        self.cp = np.zeros((b, 6))
        self.nu_max = np.zeros((b, 3))
        self.l_inv = np.zeros((b, 4, 3))
        for i, (outer, c) in enumerate(zip(rows, inner)):
            if isinstance(c, AfsmcController):
                self.acfg[i] = c._cfg[0]
                self.centers[i] = c._centers
            elif isinstance(c, LqiController):
                self.gain[i], self.gain_int[i] = c.gain, c.gain_int
                self.cp[i, 5] = float(c._anti_windup)
            else:
                self.gain[i] = c.gain
            self.l_inv[i] = c.allocator.L_inv
            self.nu_max[i] = c._nu_max
            self.cp[i, 0:2] = float(c.limit.active), float(np.all(c.limit.one_sided))
            if isinstance(outer, VoltOutput):
                self.cp[i, 2:5] = 1.0, outer.rig.thrust_per_volt, outer.rig.bias_voltage
        self.theta = np.zeros((b, 3, m, m))
        self.s_prev, self.sdot = np.zeros((b, 3)), np.zeros((b, 3))
        self.has_prev = np.zeros(b, dtype=np.int64)
        self.integral, self.excess = np.zeros((b, 3)), np.zeros((b, 3))

    def run(self, k0: int, ref: _Floats) -> Tuple[_Floats, _Floats, _Floats, _Floats]:
        """Run the steps k0 .. k0 + C - 1 (within one noise block).

        Parameters
        ----------
        k0 : int
            The first step.
        ref : ndarray, shape (B, C, 3)
            y_d of the steps (rad).

        Returns
        -------
        x, u, f, y : ndarray, shapes (B, C, 6), (B, C, 4), (B, C, 4), (B, C, 6)
            The state at each step, the command, the applied forces, what the sensors gave.

        """
        b, c = self.x.shape[0], ref.shape[1]
        noise = (self.noise.steps(k0, c) if self.noise is not None else np.zeros((b, 0, 3)))
        out_x, out_y = np.empty((b, c, 6)), np.empty((b, c, 6))
        out_u, out_f = np.empty((b, c, 4)), np.empty((b, c, 4))
        _run_block(k0, c, self.dt, np.ascontiguousarray(ref), self.pp, self.signed,
                   self.sat_active, self.yaw_on, self.fm, self.x, self.f_prev, self.div,
                   self.hw, self.delay, self.held, np.ascontiguousarray(noise),
                   self.noise is not None, self.sens, self.fb, self.fa, self.hist_th,
                   self.hist_rt, self.started, self.ap, self.ai, self.scale, self.volts,
                   self.speed, self.current, self.kind, self.acfg, self.centers, self.theta,
                   self.s_prev, self.sdot, self.has_prev, self.gain, self.gain_int,
                   self.integral, self.cp, self.nu_max, self.excess, self.l_inv,
                   out_x, out_u, out_f, out_y)
        return out_x, out_u, out_f, out_y


def _fault_arrays(faults: FaultModel, b: int) -> _Floats:
    """Return a fault model's state as the kernel takes it, (B, 4, 8)."""
    parts = (faults.pending_mode, faults.pending_lam, faults.pending_stuck,
             faults.pending_at, faults.mode, faults.lam, faults.held, faults.since)
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(p, dtype=float), (b, 4))
                                          for p in parts], axis=-1))


def run_fused(loop: LoopStepper, controllers: Sequence[Tuple[LoopController, int]],
              ref_table: _Floats, observe: Optional[Any] = None) -> npt.NDArray[np.int64]:
    """Run a batch's loop for ``len(ref_table)`` steps, a block per call.

    Parameters
    ----------
    loop : LoopStepper
        Freshly made, batch shape (B,).
    controllers : sequence of (controller, int)
        :func:`supported`, reset to their rows.
    ref_table : ndarray, shape (N, 3) or (N, B, 3)
        y_d per step (rad).
    observe : callable, optional
        ``observe(k0, x, u, f, y)`` after each block, with the arrays (B, C, width) of
        :meth:`FusedLoop.run`.

    Returns
    -------
    ndarray of int, shape (B,)
        The first step whose new state was out of bounds, -1 if none.

    """
    fused = FusedLoop(loop, controllers)
    b = fused.x.shape[0]
    n = len(ref_table)
    for k0 in range(0, n, BLOCK):
        ref = ref_table[k0:k0 + BLOCK]
        ref = (np.broadcast_to(ref[None], (b,) + ref.shape) if ref.ndim == 2
               else ref.transpose(1, 0, 2))
        out = fused.run(k0, ref)
        if observe is not None:
            observe(k0, *out)
    return fused.div
