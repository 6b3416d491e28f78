"""The closed loop's integrator: fixed-step RK4 on (θ, θ̇, x) with the
actuator's Coulomb stick–slip state machine.

The equations are those of :mod:`zmp_analysis.controller.simulation`; this
module only integrates them, in scalar ``math`` on the three states, one Python
loop iteration per step. A step in which the body may stop, start to slip or
cross a kink of the friction compensation (Eq. 10, at |θ̇| = B) is re-done
through that event, located by bisection to 1e-13 s, so the integrator keeps
its fourth order across events.
"""

from __future__ import annotations

import math

import numpy as np

from zmp_analysis.errors import SimulationError

__all__ = ["ClosedLoop", "integrate"]


class ClosedLoop:
    """Coefficients of the closed loop (scalars) and the RK4 steps (pure ``math``).

    Parameters
    ----------
    plant : PlantParameters
        Gives J [kg m²] and hMg [N m/rad].
    gains : (ac, bc, cc, dc, kp, kd) float
        Compensator realisation ``ẋ = ac x + bc e``, ``τ = cc x + dc e``
        (:func:`zmp_analysis.controller.design.compensator_ss`; zeros for the
        conventional controller) and the PD gains Kp [N m/rad], Kd [N m s/rad]
        (zeros for the proposed one).
    coulomb_Nm : float
        Coulomb friction Fc of the actuator [N m].
    comp_Nm, comp_band_rad_s : float
        F̂c [N m] and B [rad/s] of the friction compensation (Eq. 10); 0 switches it off.
    """

    def __init__(self, plant, gains, coulomb_Nm, comp_Nm=0.0, comp_band_rad_s=1.0):
        self.J = plant.roll_inertia_kgm2
        self.hmg = plant.gravity_moment_Nm
        self.ac, self.bc, self.cc, self.dc, self.kp, self.kd = gains
        self.fc = coulomb_Nm
        self.comp_on = comp_Nm > 0.0
        self.comp_max = comp_Nm
        self.comp_slope = comp_Nm / comp_band_rad_s
        self.comp_band = comp_band_rad_s

    def comp(self, om: float) -> float:
        """Friction compensation of Eq. 10 at the roll rate ``om`` [N m] (0 when switched off)."""
        if not self.comp_on:
            return 0.0
        cm = self.comp_max
        return min(cm, max(-cm, self.comp_slope * om))

    def comp_region(self, om: float) -> int:
        """Branch of Eq. 10 at ``om``: +1 above the band, −1 below it, 0 inside (or compensation off)."""
        if not self.comp_on:
            return 0
        band = self.comp_band
        return (om > band) - (om < -band)

    def slip_moment(self, sgn: float) -> float:
        """Friction moment while slipping in direction ``sgn`` [N m]."""
        return -self.fc * sgn

    def net_moment(self, th, om, x, q, r, tr):
        """Roll moment without friction [N m]: τ + τ_c(θ̇) + hMg sinθ + q cosθ (q = h(Mvω − F))."""
        tau = self.cc * x + self.dc * (r - om) + self.kp * (tr - th) + self.kd * (r - om) + self.comp(om)
        return tau + self.hmg * math.sin(th) + q * math.cos(th)

    def slip_step(self, y, h, stages, ff):
        """One RK4 step while slipping with friction moment ``ff`` [N m] (constant over the step).

        ``y`` is the state (θ [rad], θ̇ [rad/s], x); ``stages`` holds the inputs
        ``(q [N m], r [rad/s], θ_ref [rad])`` at the step's start, middle and end.
        The compensation τ_c(θ̇) of Eq. 10 is evaluated at every stage: it is a
        continuous function of the state, so RK4 integrates it like any other term.
        """
        th, om, x = y
        (q0, r0, tr0), (q1, r1, tr1), (q2, r2, tr2) = stages
        J, hmg, ac, bc, cc, de, kp = self.J, self.hmg, self.ac, self.bc, self.cc, self.dc + self.kd, self.kp
        sin, cos = math.sin, math.cos
        comp_on, cm, ck = self.comp_on, self.comp_max, self.comp_slope
        e = r0 - om
        tc = min(cm, max(-cm, ck * om)) if comp_on else 0.0
        k1t = om
        k1o = (cc * x + de * e + kp * (tr0 - th) + tc + hmg * sin(th) + q0 * cos(th) + ff) / J
        k1x = ac * x + bc * e
        hh = 0.5 * h
        th2, om2, x2 = th + hh * k1t, om + hh * k1o, x + hh * k1x
        e = r1 - om2
        tc = min(cm, max(-cm, ck * om2)) if comp_on else 0.0
        k2t = om2
        k2o = (cc * x2 + de * e + kp * (tr1 - th2) + tc + hmg * sin(th2) + q1 * cos(th2) + ff) / J
        k2x = ac * x2 + bc * e
        th3, om3, x3 = th + hh * k2t, om + hh * k2o, x + hh * k2x
        e = r1 - om3
        tc = min(cm, max(-cm, ck * om3)) if comp_on else 0.0
        k3t = om3
        k3o = (cc * x3 + de * e + kp * (tr1 - th3) + tc + hmg * sin(th3) + q1 * cos(th3) + ff) / J
        k3x = ac * x3 + bc * e
        th4, om4, x4 = th + h * k3t, om + h * k3o, x + h * k3x
        e = r2 - om4
        tc = min(cm, max(-cm, ck * om4)) if comp_on else 0.0
        k4t = om4
        k4o = (cc * x4 + de * e + kp * (tr2 - th4) + tc + hmg * sin(th4) + q2 * cos(th4) + ff) / J
        k4x = ac * x4 + bc * e
        h6 = h / 6.0
        return (
            th + h6 * (k1t + 2.0 * (k2t + k3t) + k4t),
            om + h6 * (k1o + 2.0 * (k2o + k3o) + k4o),
            x + h6 * (k1x + 2.0 * (k2x + k3x) + k4x),
        )

    def stick_step(self, x, h, r0, r1, r2):
        """One RK4 step of the compensator state while the body sticks (θ̇ = 0)."""
        ac, bc = self.ac, self.bc
        k1 = ac * x + bc * r0
        k2 = ac * (x + 0.5 * h * k1) + bc * r1
        k3 = ac * (x + 0.5 * h * k2) + bc * r1
        k4 = ac * (x + h * k3) + bc * r2
        return x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)


def _bisect(g, h: float, tol_s: float = 1e-13) -> float:
    """Smallest-found root of ``g`` on (0, h] with ``g(0+) > 0`` and ``g(h) <= 0`` (returns the h side)."""
    lo, hi = 0.0, h
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if g(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def integrate(model: ClosedLoop, inputs, t_grid_fn, n_steps: int, n_sub: int, h: float, y0, fall_limit):
    """Fixed-step RK4 over ``n_steps`` steps with the stick–slip state machine.

    Parameters
    ----------
    model : ClosedLoop
    inputs : (Q, R, TR) lists of float
        On the half-step grid (length ``2 n_steps + 1``): ``q = h (M v ω − F)``
        [N m], the roll-rate reference [rad/s] and the roll reference [rad].
    t_grid_fn : callable
        ``t_grid_fn(times) -> (Q, R, TR)`` at arbitrary times [s], for the
        sub-steps of an event.
    n_steps, n_sub : int
        Integration steps, and steps per log sample.
    h : float
        Step [s].
    y0 : (θ, θ̇, x) float
        Initial state [rad], [rad/s], compensator state.
    fall_limit : float
        |θ| beyond which the robot has fallen [rad].

    Returns
    -------
    θ, θ̇, x, stuck, friction sign : (n_steps // n_sub + 1,) arrays on the log grid
    events : int
        Stick/slip transitions and Eq. 10 kinks located.

    Raises
    ------
    SimulationError
        The roll leaves the fall limit or is not finite.
    """
    Q, R, TR = inputs  # lists on the half-step grid, length 2 n_steps + 1
    S = list(zip(Q, R, TR))
    th, om, x = y0
    fc = model.fc
    friction = fc > 0.0 or model.comp_on  # the event path also locates the kinks of Eq. 10
    n_log = n_steps // n_sub + 1
    out_th = np.empty(n_log)
    out_om = np.empty(n_log)
    out_x = np.empty(n_log)
    out_stuck = np.zeros(n_log, dtype=bool)
    out_sign = np.zeros(n_log)
    stuck, sgn = _initial_contact(model, y0, Q[0], R[0], TR[0]) if friction else (False, 0.0)
    out_th[0], out_om[0], out_x[0], out_stuck[0], out_sign[0] = th, om, x, stuck, sgn
    events = 0
    slip_step, stick_step, net_moment = model.slip_step, model.stick_step, model.net_moment
    comp_on, comp_region = model.comp_on, model.comp_region
    k_log = 1
    for i in range(n_steps):
        j = 2 * i
        if not friction:
            th, om, x = slip_step((th, om, x), h, (S[j], S[j + 1], S[j + 2]), 0.0)
        else:
            fast = False
            if not stuck:
                trial = slip_step((th, om, x), h, (S[j], S[j + 1], S[j + 2]), model.slip_moment(sgn))
                if sgn * trial[1] > 0.0 and (not comp_on or comp_region(trial[1]) == comp_region(om)):
                    th, om, x = trial
                    fast = True
            elif abs(net_moment(th, 0.0, x, Q[j], R[j], TR[j])) <= fc:
                x_new = stick_step(x, h, R[j], R[j + 1], R[j + 2])
                if abs(net_moment(th, 0.0, x_new, Q[j + 2], R[j + 2], TR[j + 2])) <= fc:
                    x = x_new
                    fast = True
            if not fast:
                th, om, x, stuck, sgn, n_ev = _advance_events(model, t_grid_fn, i * h, h, (th, om, x), stuck, sgn)
                events += n_ev
        if not (abs(th) <= fall_limit):
            raise _fall_error(th, (i + 1) * h, fall_limit)
        if (i + 1) % n_sub == 0:
            out_th[k_log], out_om[k_log], out_x[k_log] = th, om, x
            out_stuck[k_log], out_sign[k_log] = stuck, sgn
            k_log += 1
    return out_th, out_om, out_x, out_stuck, out_sign, events


def _initial_contact(model: ClosedLoop, y0, q: float, r: float, tr: float) -> tuple[bool, float]:
    """Whether the body starts stuck, and the sign of its slip (0 while stuck), from the state ``y0``."""
    th, om, x = y0
    if om != 0.0:
        return False, math.copysign(1.0, om)
    m0 = model.net_moment(th, om, x, q, r, tr)
    if abs(m0) <= model.fc:
        return True, 0.0
    return False, math.copysign(1.0, m0)


def _fall_error(th: float, t_s: float, fall_limit: float) -> SimulationError:
    """The error for a roll ``th`` [rad] beyond ``fall_limit`` [rad] (or not finite) at ``t_s`` [s]."""
    if not math.isfinite(th):
        return SimulationError(f"simulation diverged (roll is not finite) at t = {t_s:.4f} s")
    return SimulationError(
        f"robot falls: |roll| = {math.degrees(abs(th)):.1f} deg exceeds the fall limit "
        f"{math.degrees(fall_limit):.1f} deg at t = {t_s:.4f} s (roll {th:.4f} rad); "
        "the closed loop is unstable"
    )


def _advance_events(model: ClosedLoop, t_grid_fn, t0: float, h: float, y, stuck: bool, sgn: float):
    """Advance one step of length h from t0 through any stick/slip transitions inside it."""
    fc = model.fc
    band = model.comp_band
    th, om, x = y
    t_a, t_b = t0, t0 + h
    events = 0

    def inp(ta, dt):
        q, r, tr = t_grid_fn(np.array([ta, ta + 0.5 * dt, ta + dt]))
        return q, r, tr

    while t_b - t_a > 1e-15:
        if events > 200:
            raise SimulationError(f"stick-slip chattering: more than 200 transitions in one step at t = {t0:.6f} s")
        if stuck:
            q, r, tr = t_grid_fn(np.array([t_a]))
            m = model.net_moment(th, 0.0, x, q[0], r[0], tr[0])
            if abs(m) > fc:
                stuck, sgn, om = False, math.copysign(1.0, m), 0.0
                events += 1
                continue

            def stick_to(dt):
                q, r, tr = inp(t_a, dt)
                xn = model.stick_step(x, dt, r[0], r[1], r[2])
                return xn, model.net_moment(th, 0.0, xn, q[2], r[2], tr[2])

            x_end, m_end = stick_to(t_b - t_a)
            if abs(m_end) <= fc:
                x, om = x_end, 0.0
                t_a = t_b
                continue
            dt = _bisect(lambda d: fc - abs(stick_to(d)[1]), t_b - t_a)
            x, m = stick_to(dt)
            t_a += dt
            stuck, sgn, om = False, math.copysign(1.0, m), 0.0
            events += 1
            continue

        def slip_to(dt, sgn=sgn):
            q, r, tr = inp(t_a, dt)
            return model.slip_step((th, om, x), dt, tuple(zip(q, r, tr)), model.slip_moment(sgn))

        end = slip_to(t_b - t_a)
        reg_a, reg_b = model.comp_region(om), model.comp_region(end[1])
        if reg_a != 0 and reg_b != reg_a:
            # Eq. 10 leaves its saturated branch (|θ̇| falls to B): locate the kink, step to it
            dt = _bisect(lambda d, s=reg_a: s * slip_to(d)[1] - band, t_b - t_a)
            th, om, x = slip_to(dt)
            t_a += dt
            events += 1
            continue
        if sgn * end[1] > 0.0:
            if reg_a == 0 and reg_b != 0:
                # Eq. 10 enters its saturated branch (|θ̇| rises to B): locate the kink
                dt = _bisect(lambda d, s=reg_b: band - s * slip_to(d)[1], t_b - t_a)
                th, om, x = slip_to(dt)
                t_a += dt
                events += 1
                continue
            th, om, x = end
            t_a = t_b
            continue
        dt = _bisect(lambda d: sgn * slip_to(d)[1], t_b - t_a)
        th, _om, x = slip_to(dt)
        om = 0.0
        t_a += dt
        events += 1
        q, r, tr = t_grid_fn(np.array([t_a]))
        m = model.net_moment(th, 0.0, x, q[0], r[0], tr[0])
        if abs(m) <= fc:
            stuck, sgn = True, 0.0
        else:
            sgn = math.copysign(1.0, m)
    return th, om, x, stuck, sgn, events
