"""The equations of motion written once, for NumPy and for compiled kernels alike.

Every function here is plain arithmetic on scalars or on NumPy arrays of any
shape (elementwise), and is marked :func:`wmrsim._jit.jitable` (registered
with numba's ``register_jitable`` when the kernels load): called from Python
it runs as ordinary Python/NumPy; called from a numba kernel it is compiled
into it. :mod:`wmrsim.physics.dynamics` (the NumPy API) and
:mod:`wmrsim.sim.kernels` (the compiled fast paths) both call these functions, so
the physics cannot drift between the two.

The parameter vector ``p`` (see :func:`wmrsim.physics.dynamics.parameter_vector`) is::

    p = [m, x_bc, y_bc, b_u, b_v, b_r, Dinv_00, Dinv_01, ..., Dinv_22]

in kg, m, m, N s/m, N s/m, N m s/rad and the row-major entries of ``D^-1``;
the ``P_*`` constants name its entries (numba reads module constants as
compile-time constants, so the names cost nothing in a kernel).
"""

from __future__ import annotations

import math

import numpy as np

from wmrsim._jit import jitable

#: Entries of the parameter vector ``p``: mass (kg), centre-of-mass offset (m), viscous
#: coefficients (N s/m, N s/m, N m s/rad), then ``D^-1`` row by row from ``P_D_INV``.
P_MASS, P_X_BC, P_Y_BC, P_B_U, P_B_V, P_B_R, P_D_INV = 0, 1, 2, 3, 4, 5, 6
#: Length of the parameter vector ``p``.
N_PARAMETERS = P_D_INV + 9
#: Names of the body-frame state ``[x, y, psi, u, v, r]`` of :func:`body_rates`, for messages.
BODY_STATES = ("eta[0] (x)", "eta[1] (y)", "eta[2] (psi)", "zeta[0] (u)", "zeta[1] (v)",
               "zeta[2] (r)")
#: Half-angle increments up to this size (rad) use the polynomial in
#: :func:`rotate_by`; larger ones call the library sine and cosine.
POLYNOMIAL_ANGLE = 0.5


@jitable
def mass_matrix_rows(m, i_cz, x_bc, y_bc):
    """Rows of the mass matrix ``D`` (kg, kg m, kg m^2).

    ``[[m, 0, -m y_bc], [0, m, m x_bc], [-m y_bc, m x_bc, I_cz + m (x_bc^2 + y_bc^2)]]``
    """
    zero = 0.0 * m
    return (
        (m, zero, -m * y_bc),
        (zero, m, m * x_bc),
        (-m * y_bc, m * x_bc, i_cz + m * (x_bc * x_bc + y_bc * y_bc)),
    )


@jitable
def inverse_mass_matrix_rows(m, i_cz, x_bc, y_bc):
    """Rows of ``D^-1`` in closed form (1/kg, 1/(kg m), 1/(kg m^2)).

    ``[[1/m + y_bc^2/I, -x_bc y_bc/I, y_bc/I], [-x_bc y_bc/I, 1/m + x_bc^2/I, -x_bc/I],
    [y_bc/I, -x_bc/I, 1/I]]`` with ``I = I_cz``: the Schur complement of the
    translational block is ``I_cz`` itself, so no cancellation can make ``D``
    look singular however far the centre of mass is from B.
    """
    a, b = 1.0 / m, 1.0 / i_cz
    return (
        (a + y_bc * y_bc * b, -x_bc * y_bc * b, y_bc * b),
        (-x_bc * y_bc * b, a + x_bc * x_bc * b, -x_bc * b),
        (y_bc * b, -x_bc * b, b),
    )


@jitable
def spin_inertia(wheel_inertia, gear_ratio, rotor_inertia):
    """A wheel's spin inertia about its axle with its motor, ``J = I_w + N^2 I_rotor`` (kg m^2).

    The rotor turns ``N`` times faster than the wheel, so its inertia is
    reflected through the gearbox by ``N^2`` (SPEC, "Drive train").
    """
    return wheel_inertia + gear_ratio * gear_ratio * rotor_inertia


@jitable
def drive_inertia_rows(h, spin):
    """Rows of ``H^T diag(J) H`` (kg, kg m, kg m^2): the spinning wheels' share of the mass matrix.

    ``h`` is ``H`` (n x 3, rad/s per m/s, m/s, rad/s), ``spin`` the wheels'
    spin inertias ``J`` (n,). Rolling wheels spin at ``phidot = H zeta`` with
    ``H`` constant in body axes, so eliminating each axle equation
    ``J_i phidot_ddot_i = tau_w,i - r_i f_i`` adds this to ``D`` and nothing
    to ``n(zeta)`` (SPEC, "Drive train"): ``(D + H^T diag(J) H) zeta_dot +
    n(zeta) = H^T tau_w``.
    """
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for i in range(h.shape[0]):
        j, h0, h1, h2 = spin[i], h[i, 0], h[i, 1], h[i, 2]
        a00 += j * h0 * h0
        a01 += j * h0 * h1
        a02 += j * h0 * h2
        a11 += j * h1 * h1
        a12 += j * h1 * h2
        a22 += j * h2 * h2
    return ((a00, a01, a02), (a01, a11, a12), (a02, a12, a22))


@jitable
def motor_current_rate(voltage, current, phidot, resistance, inductance, back_emf, gear_ratio):
    """``di/dt = (V - R i - k_e N phidot) / L`` (A/s) of a DC motor with inductance."""
    return (voltage - resistance * current - back_emf * gear_ratio * phidot) / inductance


@jitable
def quasi_static_current(voltage, phidot, resistance, back_emf, gear_ratio):
    """``i = (V - k_e N phidot) / R`` (A): a DC motor whose inductance is neglected."""
    return (voltage - back_emf * gear_ratio * phidot) / resistance


@jitable
def motor_damping(efficiency, gear_ratio, torque_constant, back_emf, resistance, kp):
    """``eta N k_t (k_e N + kp) / R`` (N m s/rad): how a quasi-static motor's wheel torque falls
    per unit of spin rate, from its back-EMF and a speed loop's proportional gain ``kp``
    (V s/rad; 0 without a loop), while it drives the wheel."""
    return efficiency * gear_ratio * torque_constant * (back_emf * gear_ratio + kp) / resistance


@jitable
def gearbox_torque(current, phidot, torque_constant, gear_ratio, efficiency):
    """The wheel torque of a motor current through its gearbox (N m).

    ``tau_w = eta N k_t i`` while the motor drives the wheel (``i phidot >= 0``)
    and ``tau_w = N k_t i / eta`` while the wheel drives the motor: the
    gearbox loses power in the direction it flows, so a back-driven motor
    never creates energy (SPEC, "Drive train").
    """
    back_driven = current * phidot < 0.0  # branch-free: scalars and arrays alike
    return gear_ratio * torque_constant * current * (
        efficiency + back_driven * (1.0 / efficiency - efficiency))


#: Motor slots of :func:`motor_drive` (one per wheel, up to four), and numbers per slot.
MOTOR_SLOTS, MOTOR_FIELDS = 4, 16
#: The motors' own states in :func:`motor_drive`: a current per slot (A), then a speed-loop
#: integral per slot (rad).
MOTOR_STATES = 2 * MOTOR_SLOTS


@jitable
def motor_slot(motors, o, command, u, v, r, current, integral):
    """One DC motor of :func:`motor_drive`, whose numbers start at ``motors[o]``.

    Returns its wheel torque (N m), ``di/dt`` (A/s; 0 for a quasi-static
    motor), the rate of its speed-loop integral (rad/s; 0 without a loop)
    and its powers (W): supplied ``V_a i`` (``V_a`` the applied voltage, lower
    than the command's while the driver limits the current), lost in
    the winding ``R i^2`` and in the gearbox ``(N k_t i - tau_w) phidot``; from
    the command ``c``, the body velocity and the motor's own states (SPEC,
    "Drive train"; :class:`wmrsim.sim.motors.MotorDrive`)::

        phidot = H_i zeta,   e = c - phidot
        V = clip(kp e + ki integral + feed c, +-V_max)
        L > 0:  di/dt = (V_a - R i - k_e N phidot) / L with the driver's current limit
                V_a = clip(V, k_e N phidot +- R i_max): the voltage at which the
                limit current would flow, so i approaches i_max with the time
                constant L / R and never passes it
        L = 0:  i = clip((V - k_e N phidot) / R, +-i_max), V_a = R i + k_e N phidot
        tau_w = clip(gearbox_torque(i), +-tau_max)
        d integral/dt = loop e, stopped while V is clipped and e pushes further

    ``feed`` is the command's scale (1 for volts, the supply voltage for duty
    cycles, with ``kp = ki = 0``) or the loop's feed-forward ``k_e N`` (or 0).
    Elementwise over arrays of states (NumPy) as over scalars (kernels).
    """
    h0, h1, h2 = motors[o], motors[o + 1], motors[o + 2]
    phidot = h0 * u + h1 * v + h2 * r
    k_t, k_e, resistance, ratio = motors[o + 3], motors[o + 4], motors[o + 5], motors[o + 6]
    i_max, feed, v_max, t_max = motors[o + 8], motors[o + 9], motors[o + 10], motors[o + 11]
    inductance = motors[o + 12]
    error = command - phidot
    raw = motors[o + 13] * error + motors[o + 14] * integral + feed * command
    voltage = np.minimum(np.maximum(raw, -v_max), v_max)
    emf = k_e * ratio * phidot
    if inductance > 0.0:
        margin = resistance * i_max  # the driver's current limit, as a voltage window
        applied = np.minimum(np.maximum(voltage, emf - margin), emf + margin)
        rate = motor_current_rate(applied, current, phidot, resistance, inductance, k_e, ratio)
    else:
        free = quasi_static_current(voltage, phidot, resistance, k_e, ratio)
        current = np.minimum(np.maximum(free, -i_max), i_max)
        held = current != free  # then the driver applies the voltage of the held current
        applied = voltage + held * (resistance * current + emf - voltage)  # (branch-free)
        rate = 0.0 * phidot
    torque = gearbox_torque(current, phidot, k_t, ratio, motors[o + 7])
    torque = np.minimum(np.maximum(torque, -t_max), t_max)
    windup = (np.abs(raw) > v_max) & (error * raw > 0.0)
    return (torque, rate, motors[o + 15] * error * (1.0 - windup), applied * current,
            resistance * current * current, (ratio * k_t * current - torque) * phidot)


@jitable
def motor_drive(motors, c0, c1, c2, c3, u, v, r, q):
    """Body wrench ``H^T tau_w`` of DC motors commanded ``c0 .. c3`` (N, N, N m), the
    rates of their own states ``q`` (:data:`MOTOR_STATES`: currents, then speed-loop
    integrals) and their total powers (W: supplied, copper loss, gearbox loss), as
    ``(F_x, F_y, M_z, q_dot, (P_electrical, P_copper, P_gearbox))``.

    ``motors`` holds :data:`MOTOR_FIELDS` numbers per slot: the wheel's row of
    ``H`` (3), ``k_t``, ``k_e``, ``R``, ``N``, ``eta``, the current limit, the
    command's feed (see :func:`motor_slot`), the voltage limit, the wheel's
    torque limit, ``L`` (0: quasi-static), ``kp``, ``ki`` and the loop flag
    (1 with a speed loop, else 0); 64 numbers. An unused slot has zero ``H``,
    feed and limits and a nonzero ``R``, so its current is 0 rather than
    0/0. A quasi-static motor's current and a loop-less motor's integral are
    not states: their rates are 0 and their entries of ``q`` unread.
    """
    t0, a0, b0, e0, c_0, g0 = motor_slot(motors, 0, c0, u, v, r, q[0], q[4])
    t1, a1, b1, e1, c_1, g1 = motor_slot(motors, MOTOR_FIELDS, c1, u, v, r, q[1], q[5])
    t2, a2, b2, e2, c_2, g2 = motor_slot(motors, 2 * MOTOR_FIELDS, c2, u, v, r, q[2], q[6])
    t3, a3, b3, e3, c_3, g3 = motor_slot(motors, 3 * MOTOR_FIELDS, c3, u, v, r, q[3], q[7])
    f = 2 * MOTOR_FIELDS
    g = 3 * MOTOR_FIELDS
    return (motors[0] * t0 + motors[MOTOR_FIELDS] * t1 + motors[f] * t2 + motors[g] * t3,
            motors[1] * t0 + motors[MOTOR_FIELDS + 1] * t1 + motors[f + 1] * t2
            + motors[g + 1] * t3,
            motors[2] * t0 + motors[MOTOR_FIELDS + 2] * t1 + motors[f + 2] * t2
            + motors[g + 2] * t3,
            (a0, a1, a2, a3, b0, b1, b2, b3),
            (e0 + e1 + e2 + e3, c_0 + c_1 + c_2 + c_3, g0 + g1 + g2 + g3))


@jitable
def coriolis(m, x_bc, y_bc, u, v, r):
    """``n(zeta) = [-m r (v + x_bc r), m r (u - y_bc r), m r (x_bc u + y_bc v)]`` (N, N, N m)."""
    return (-m * r * (v + x_bc * r), m * r * (u - y_bc * r), m * r * (x_bc * u + y_bc * v))


@jitable
def coulomb_friction(c_u, c_v, c_r, inv_smoothing, u, v, r):
    """Smooth Coulomb friction at B, ``-c tanh(zeta / eps)`` (N, N, N m).

    ``c = (c_u, c_v, c_r)`` are the friction levels (N, N, N m) and
    ``inv_smoothing = 1 / eps`` (s/m; s/rad for r): the sign of the velocity,
    smoothed over ``|zeta| < eps`` so that the equations stay differentiable.
    """
    return (-c_u * np.tanh(u * inv_smoothing), -c_v * np.tanh(v * inv_smoothing),
            -c_r * np.tanh(r * inv_smoothing))


@jitable
def tyre_forces(k_long, k_lat, x_i, y_i, inv_smoothing, u, v, r):
    """Rolling resistance and lateral friction of a tyre at ``(x_i, y_i)`` (N, body axes).

    ``(-k_long tanh((u - r y_i) / eps), -k_lat tanh((v + r x_i) / eps))`` with
    ``k_long = c_rr N_i``, ``k_lat = mu N_i`` (N) and ``inv_smoothing = 1 / eps``
    (s/m): the smooth-sign Coulomb laws of the skid-steer model (SPEC,
    "Wheels"), elementwise for arrays of wheels or of states.
    """
    return (-k_long * np.tanh((u - r * y_i) * inv_smoothing),
            -k_lat * np.tanh((v + r * x_i) * inv_smoothing))


#: Tyre slots of :func:`tyre_wrench`: a skid-steer's four (a sliding differential uses two).
TYRE_SLOTS = 4


@jitable
def tyre_wrench(tyres, u, v, r):
    """The tyres' friction as a body wrench: ``sum_i [F_long, F_lat, x F_lat - y F_long]_i``.

    ``tyres = (1 / eps, x_1, y_1, k_long_1, k_lat_1, x_2, ...)`` (17 numbers:
    1/eps in s/m, positions in m, coefficients in N) for :data:`TYRE_SLOTS`
    tyres (:func:`tyre_forces`; an unused slot has zero
    coefficients). The traction ``tau_i / r_i`` is not in it: that is the
    input ``H^T tau_w``.
    """
    f_x = f_y = m_z = 0.0
    for i in range(TYRE_SLOTS):
        x_i, y_i = tyres[1 + 4 * i], tyres[2 + 4 * i]
        lon, lat = tyre_forces(tyres[3 + 4 * i], tyres[4 + 4 * i], x_i, y_i, tyres[0], u, v, r)
        f_x += lon
        f_y += lat
        m_z += x_i * lat - y_i * lon
    return f_x, f_y, m_z


@jitable
def body_acceleration(p, u, v, r, f_x, f_y, m_z):
    """``zeta_dot = D^-1 (tau - n(zeta) - B zeta)`` (m/s^2, m/s^2, rad/s^2)."""
    n_u, n_v, n_r = coriolis(p[P_MASS], p[P_X_BC], p[P_Y_BC], u, v, r)
    g_u = f_x - n_u - p[P_B_U] * u
    g_v = f_y - n_v - p[P_B_V] * v
    g_r = m_z - n_r - p[P_B_R] * r
    d = P_D_INV
    return (
        p[d] * g_u + p[d + 1] * g_v + p[d + 2] * g_r,
        p[d + 3] * g_u + p[d + 4] * g_v + p[d + 5] * g_r,
        p[d + 6] * g_u + p[d + 7] * g_v + p[d + 8] * g_r,
    )


@jitable
def body_rates(p, c, s, u, v, r, f_x, f_y, m_z):
    """Time derivative of ``[x, y, psi, u, v, r]``: ``[J(psi) zeta, zeta_dot]``.

    ``c, s`` are ``cos psi, sin psi``, passed in so a kernel can carry them
    instead of calling the trigonometric functions at every stage.
    """
    u_dot, v_dot, r_dot = body_acceleration(p, u, v, r, f_x, f_y, m_z)
    return (c * u - s * v, s * u + c * v, r, u_dot, v_dot, r_dot)


#: Increments up to this size (rad) take the short series of :func:`increment_series`.
SERIES_ANGLE = 0.125


@jitable
def increment_series(angle):
    """``(sin angle, cos angle)`` from their Taylor series to degree 9 and 10.

    For ``|angle| <= SERIES_ANGLE`` (0.125 rad) the first omitted terms,
    ``angle^11 / 11!`` and ``angle^12 / 12!``, are below 3e-18: the series is
    exact to round-off. Pure multiply-adds with constant coefficients (no
    division), so it costs a fifth of a library call and vectorises.
    """
    a2 = angle * angle
    sin_a = angle * (1.0 - a2 * (1.0 / 6.0) * (1.0 - a2 * (1.0 / 20.0) * (
        1.0 - a2 * (1.0 / 42.0) * (1.0 - a2 * (1.0 / 72.0)))))
    cos_a = 1.0 - a2 * 0.5 * (1.0 - a2 * (1.0 / 12.0) * (1.0 - a2 * (1.0 / 30.0) * (
        1.0 - a2 * (1.0 / 56.0) * (1.0 - a2 * (1.0 / 90.0)))))
    return sin_a, cos_a


@jitable
def rotate_by_series(c, s, angle):
    """``(cos(psi + angle), sin(psi + angle))`` for ``|angle| <= SERIES_ANGLE``, branch-free."""
    sin_a, cos_a = increment_series(angle)
    return c * cos_a - s * sin_a, s * cos_a + c * sin_a


@jitable
def renormalised(c, s):
    """``(c, s)`` scaled so that ``c^2 + s^2 = 1`` to first order (one Newton step)."""
    scale = 1.5 - 0.5 * (c * c + s * s)
    return c * scale, s * scale


@jitable
def rotate_by(c, s, angle):
    """``(cos(psi + angle), sin(psi + angle))`` from ``c = cos psi``, ``s = sin psi``.

    Increments up to :data:`SERIES_ANGLE` take :func:`increment_series`; up
    to ``|angle| <= 0.5`` rad their Taylor series to degree 13 and 14
    (truncation below 1e-17), which is pure arithmetic; larger increments use
    :func:`math.sin` and :func:`math.cos`.
    """
    if abs(angle) <= SERIES_ANGLE:
        sin_a, cos_a = increment_series(angle)
    elif abs(angle) > POLYNOMIAL_ANGLE:
        sin_a, cos_a = math.sin(angle), math.cos(angle)
    else:
        a2 = angle * angle
        sin_a = angle * (1.0 - a2 * (1.0 / 6.0) * (1.0 - a2 * (1.0 / 20.0) * (
            1.0 - a2 * (1.0 / 42.0) * (1.0 - a2 * (1.0 / 72.0) * (
                1.0 - a2 * (1.0 / 110.0) * (1.0 - a2 * (1.0 / 156.0)))))))
        cos_a = 1.0 - a2 * 0.5 * (1.0 - a2 * (1.0 / 12.0) * (1.0 - a2 * (1.0 / 30.0) * (
            1.0 - a2 * (1.0 / 56.0) * (1.0 - a2 * (1.0 / 90.0) * (
                1.0 - a2 * (1.0 / 132.0) * (1.0 - a2 * (1.0 / 182.0)))))))
    return c * cos_a - s * sin_a, s * cos_a + c * sin_a


#: Largest increment (rad) :func:`rotate_by_polynomial` handles: eight times the polynomial's range.
POLYNOMIAL_RANGE = 8 * POLYNOMIAL_ANGLE


@jitable
def rotate_by_polynomial(c, s, angle):
    """Branch-free :func:`rotate_by` for ``|angle| <= 4`` rad, for vectorised kernels.

    The increment's sine and cosine come from the same Taylor series at
    ``angle / 8``, doubled three times (``sin 2a = 2 sin a cos a``,
    ``cos 2a = 1 - 2 sin^2 a``); the result is then renormalised so that
    ``c^2 + s^2 = 1`` does not drift over many steps. Pure arithmetic: no
    library calls, so a loop over robots compiles to SIMD instructions.
    """
    a = 0.125 * angle
    a2 = a * a
    sin_a = a * (1.0 - a2 * (1.0 / 6.0) * (1.0 - a2 * (1.0 / 20.0) * (1.0 - a2 * (1.0 / 42.0) * (
        1.0 - a2 * (1.0 / 72.0) * (1.0 - a2 * (1.0 / 110.0) * (1.0 - a2 * (1.0 / 156.0)))))))
    cos_a = 1.0 - a2 * 0.5 * (1.0 - a2 * (1.0 / 12.0) * (1.0 - a2 * (1.0 / 30.0) * (
        1.0 - a2 * (1.0 / 56.0) * (1.0 - a2 * (1.0 / 90.0) * (1.0 - a2 * (1.0 / 132.0))))))
    for _ in range(3):
        sin_a, cos_a = 2.0 * sin_a * cos_a, 1.0 - 2.0 * sin_a * sin_a
    return renormalised(c * cos_a - s * sin_a, s * cos_a + c * sin_a)


@jitable
def matrix_vector(a, x0, x1, x2):
    """``a @ [x0, x1, x2]`` for a 3 x 3 array or tuple of rows ``a``, as a tuple."""
    return (
        a[0][0] * x0 + a[0][1] * x1 + a[0][2] * x2,
        a[1][0] * x0 + a[1][1] * x1 + a[1][2] * x2,
        a[2][0] * x0 + a[2][1] * x1 + a[2][2] * x2,
    )
