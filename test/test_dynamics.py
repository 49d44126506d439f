"""
Equations of motion against independent oracles (closed forms, energy conservation).

Each test builds a vehicle from the bundled rocket's YAML with a few fields changed and
integrates ``dynamics.VehicleModel``'s derivative with ``integrator.solve`` at tight
tolerances, so the only error left is the model's. Tolerances are stated with their reason.
"""
import math

from forrocket_ros import constants
from forrocket_ros.core.dynamics import Mode, VehicleModel
from forrocket_ros.core.frames import (dcm_ned_ecef, dcm_to_quat, euler321_to_dcm, llh_to_ecef,
                                       mat_mul, mat_t_vec, quat_to_dcm)
from forrocket_ros.core.integrator import solve
import pytest
from rocket_cases import make_config


def inert_aero(**changes):
    """Return the changes that remove every aerodynamic force and moment."""
    base = {'vehicle__aero': {'ca': 0.0, 'cn_alpha': 0.0, 'x_cp': 1.0, 'cl_delta': 0.0,
                              'clp': 0.0, 'cmq': 0.0, 'cnr': 0.0},
            'wind': {'model': 'none'}}
    base.update(changes)
    return base


def coast_mode():
    """Return a free-flight Mode with the engine off."""
    m = Mode('free')
    m.t_ign = 0.0
    m.burned_out = True
    return m


def state_at(model, lat, lon, h, v_air_ned, c_bn, omega_b):
    """Return a free-flight state at t = 0 with air-relative velocity v_air_ned (no wind)."""
    r = llh_to_ecef(lat, lon, h)
    c_ne = dcm_ned_ecef(lat, lon)
    v_rel = mat_t_vec(c_ne, v_air_ned)
    w = constants.OMEGA_E
    v = (v_rel[0] - w * r[1], v_rel[1] + w * r[0], v_rel[2])     # + w x r (ECI == ECEF)
    q = dcm_to_quat(mat_mul(c_bn, c_ne))
    return model.free_state(r, v, q, omega_b)


def pinned(model, mode):
    """Return the free-flight derivative with translation frozen (a wind tunnel)."""
    def fun(t, y):
        model.mode = mode
        f = model.free_rhs(t, y)
        f[0:6] = [0.0] * 6
        return f
    return fun


def test_torque_free_precession_matches_closed_form():
    # Axisymmetric body (Iyy = Izz = I), no aerodynamics, engine off: Euler's equations give
    # p = p0 and the transverse rate turning at lambda = (I - Ixx)/I p0 in the body:
    # q = q0 cos(lambda t), r = -q0 sin(lambda t). Central gravity acts at the CG (no torque).
    cfg = make_config(**inert_aero(
        vehicle__inertia={'roll': 2.0, 'pitch': 10.0, 'yaw': 10.0}))
    model = VehicleModel(cfg)
    mode = coast_mode()
    model.mode = mode
    p0, q0 = 3.0, 0.4
    y0 = state_at(model, 0.7, 2.4, 50000.0, (0.0, 0.0, 0.0),
                  euler321_to_dcm(0.3, 1.2, 0.1), (p0, q0, 0.0))
    res = solve(model.free_rhs, (0.0, 6.0), y0, rtol=1e-11, atol=1e-12,
                t_eval=[0.5 * k for k in range(13)])
    lam = (10.0 - 2.0) / 10.0 * p0
    c0 = quat_to_dcm(y0[6:10])
    h0 = mat_t_vec(c0, (2.0 * p0, 10.0 * q0, 0.0))       # angular momentum, ECI
    for t, y in zip(res.t, res.y):
        # 1e-8 rad/s: integration at rtol 1e-11 over ~3 precession periods
        assert y[10] == pytest.approx(p0, abs=1e-8)
        assert y[11] == pytest.approx(q0 * math.cos(lam * t), abs=1e-8)
        assert y[12] == pytest.approx(-q0 * math.sin(lam * t), abs=1e-8)
        # inertial angular momentum conserved: checks the quaternion kinematics (1e-7 rel.)
        c = quat_to_dcm(y[6:10])
        h = mat_t_vec(c, (2.0 * y[10], 10.0 * y[11], 10.0 * y[12]))
        for a, b in zip(h, h0):
            assert a == pytest.approx(b, abs=1e-7 * 20.0)


def wind_tunnel(cfg, alpha0, t_end, v=200.0, h=1000.0, omega=(0.0, 0.0, 0.0), n=400):
    """Integrate attitude at fixed velocity v [m/s] north, pitched up by alpha0 [rad]."""
    model = VehicleModel(cfg)
    mode = coast_mode()
    y0 = state_at(model, 0.7, 2.4, h, (v, 0.0, 0.0), euler321_to_dcm(0.0, alpha0, 0.0), omega)
    ts = [t_end * k / n for k in range(n + 1)]
    res = solve(pinned(model, mode), (0.0, t_end), y0, rtol=1e-10, atol=1e-12, t_eval=ts)
    details = [model.free_detail(t, y, mode) for t, y in zip(res.t, res.y)]
    return model, res, details


def test_fin_cant_steady_roll_rate_and_time_constant():
    # M_x = k Q S L Cld delta + 1/4 rho V S L^2 Clp p  =>  p_ss = -2 V Cld delta k / (L Clp),
    # reached as p = p_ss (1 - exp(-t / tau)), tau = Ixx / (1/4 rho V S L^2 |Clp|).
    cld, delta_deg, clp = 1.2, 0.5, -0.08
    cfg = make_config(**inert_aero(
        vehicle__aero={'ca': 0.0, 'cn_alpha': 0.0, 'x_cp': 1.0, 'cl_delta': cld,
                       'fin_cant_deg': delta_deg, 'clp': clp, 'cmq': 0.0, 'cnr': 0.0},
        vehicle__inertia={'roll': 0.09, 'pitch': 20.0, 'yaw': 20.0}))
    v = 200.0
    model, res, details = wind_tunnel(cfg, 0.0, 2.0, v=v)
    d0 = details[0]
    length = cfg.vehicle.length
    delta = math.radians(delta_deg)
    p_ss = -2.0 * d0.airspeed * cld * delta / (length * clp)
    tau = 0.09 / (0.25 * d0.density * d0.airspeed * cfg.vehicle.reference_area * length ** 2
                  * abs(clp))
    assert d0.airspeed == pytest.approx(v, rel=1e-12)
    for t, y in zip(res.t, res.y):
        # 1e-7 relative: integration error only (rtol 1e-10)
        assert y[10] == pytest.approx(p_ss * (1.0 - math.exp(-t / tau)), abs=1e-7 * p_ss)
    assert res.y[-1][10] == pytest.approx(p_ss, rel=1e-3)    # 2 s = many tau: at steady state


def test_forrocket_fin_cant_factor_four():
    # The same vehicle read as a ForRocket file spins 4x faster (reference program: x4 fins).
    cfg = make_config(**inert_aero())
    from dataclasses import replace
    cfg4 = replace(cfg, vehicle=replace(cfg.vehicle, fin_cant_factor=4.0,
                                        fin_cant=math.radians(0.5)))
    cfg1 = replace(cfg, vehicle=replace(cfg.vehicle, fin_cant=math.radians(0.5)))
    assert VehicleModel(cfg4).roll_k == pytest.approx(4.0 * VehicleModel(cfg1).roll_k)


def _alpha_series(details):
    return [d.alpha for d in details]


def test_statically_stable_rocket_weathercocks():
    # CP 0.4 m aft of the CG: an angle of attack must produce a restoring moment; the
    # undamped short-period frequency is w_n = sqrt(Q S CNa (X_CG - X_CP) / I_yy).
    cfg = make_config(**inert_aero(
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.0, 'cmq': 0.0},
        vehicle__x_cg=1.4, vehicle__inertia={'roll': 0.1, 'pitch': 20.0, 'yaw': 20.0}))
    alpha0 = math.radians(5.0)
    model, res, details = wind_tunnel(cfg, alpha0, 4.0)
    alpha = _alpha_series(details)
    assert alpha[0] == pytest.approx(alpha0, rel=1e-9)
    # the first pitch acceleration is nose-down (reduces alpha)
    assert details[0].omega_dot_b[1] < 0.0
    d0 = details[0]
    wn = math.sqrt(d0.dynamic_pressure * cfg.vehicle.reference_area * 10.0 * 0.4 / 20.0)
    # alpha oscillates about 0: it changes sign, stays bounded by alpha0 (no damping, no
    # growth), and its period matches 2 pi / w_n (small-angle, sin(a) ~ a: 0.5 %)
    assert min(alpha) < -0.9 * alpha0
    assert max(abs(a) for a in alpha) <= alpha0 * (1.0 + 1e-6)
    crossings = [res.t[i] for i in range(1, len(alpha)) if alpha[i - 1] > 0.0 >= alpha[i]]
    period = (crossings[-1] - crossings[0]) / (len(crossings) - 1)
    assert period == pytest.approx(2.0 * math.pi / wn, rel=5e-3)
    # with pitch damping the oscillation decays
    cfg_d = make_config(**inert_aero(
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.0, 'cmq': -200.0},
        vehicle__x_cg=1.4, vehicle__inertia={'roll': 0.1, 'pitch': 20.0, 'yaw': 20.0}))
    _, _, det_d = wind_tunnel(cfg_d, alpha0, 4.0)
    tail = [abs(d.alpha) for d in det_d[-100:]]
    assert max(tail) < 0.5 * alpha0


def test_unstable_rocket_diverges():
    # CP 0.4 m ahead of the CG: the moment increases alpha, which runs away monotonically
    # (within 0.5 s it passes 50 deg; later the body tumbles and asin wraps).
    cfg = make_config(**inert_aero(
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.8, 'cmq': 0.0},
        vehicle__x_cg=1.4, vehicle__inertia={'roll': 0.1, 'pitch': 20.0, 'yaw': 20.0}))
    alpha0 = math.radians(1.0)
    _, _, details = wind_tunnel(cfg, alpha0, 0.5, n=100)
    alpha = _alpha_series(details)
    assert details[0].omega_dot_b[1] > 0.0
    assert all(b >= a for a, b in zip(alpha, alpha[1:]))
    assert alpha[-1] > 10.0 * alpha0


def test_sideslip_restoring_sign():
    # Yaw plane: the nose yawed 3 deg left of the velocity (air from the right, v_air,y > 0)
    # has beta = asin(-v_air,y/|v_air|) = -3 deg by model.md's sign; a stable rocket must
    # yaw the nose right (dr/dt > 0), back toward the velocity, as in pitch.
    cfg = make_config(**inert_aero(
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.0, 'cmq': 0.0},
        vehicle__x_cg=1.4))
    model = VehicleModel(cfg)
    mode = coast_mode()
    y0 = state_at(model, 0.7, 2.4, 1000.0, (200.0, 0.0, 0.0),
                  euler321_to_dcm(math.radians(-3.0), 0.0, 0.0), (0.0, 0.0, 0.0))
    d = model.free_detail(0.0, y0, mode)
    assert d.beta == pytest.approx(math.radians(-3.0), rel=1e-6)
    assert d.specific_force_b[1] < 0.0          # side force toward the left, against v_air,y
    assert d.omega_dot_b[2] > 0.0


def test_vertical_drag_free_coast_matches_energy_apogee():
    # At the north pole the Earth's rotation axis is the local vertical: a vertical shot
    # stays on the axis, w x r = 0, and the motion is radial in central gravity, so energy
    # conservation gives the apogee exactly: 1/2 v0^2 - GM/r0 = -GM/r_max. Height at the
    # pole = z - b. Tolerance 1 mm (integration at rtol 1e-11 over 5 km).
    cfg = make_config(**inert_aero())
    model = VehicleModel(cfg)
    mode = coast_mode()
    model.mode = mode
    v0, h0 = 300.0, 100.0
    y0 = state_at(model, math.pi / 2, 0.0, h0, (0.0, 0.0, -v0),
                  euler321_to_dcm(0.0, math.pi / 2, 0.0), (0.0, 0.0, 0.0))

    def vz(t, y):
        return y[5]
    vz.terminal = True
    vz.direction = -1
    res = solve(model.free_rhs, (0.0, 100.0), y0, rtol=1e-11, atol=1e-12, events=[vz])
    r0 = constants.B + h0
    r_max = 1.0 / (1.0 / r0 - v0 * v0 / (2.0 * constants.GM))
    z_apo = res.y_events[0][0][2] + model.r0[2]
    assert z_apo - constants.B == pytest.approx(r_max - constants.B, abs=1e-3)
    # for reference: the flat-Earth g0 estimate v^2/2g is off by ~0.1 %, not within 1 mm
    assert abs(v0 * v0 / (2 * constants.GM / r0 ** 2) - (r_max - r0)) > 1.0


def test_gravity_j2_matches_potential_gradient():
    # J2 acceleration against a numerical gradient of U = -GM/r (1 - J2 (a/r)^2 P2(z/r)).
    cfg = make_config(solver__gravity='j2')
    model = VehicleModel(cfg)

    def potential(x, y, z):
        r = math.sqrt(x * x + y * y + z * z)
        p2 = 0.5 * (3.0 * (z / r) ** 2 - 1.0)
        return -constants.GM / r * (1.0 - constants.J2 * (constants.A / r) ** 2 * p2)

    p = llh_to_ecef(0.6, 1.0, 3000.0)
    g = model.gravity(*p)
    step = 1.0
    for i in range(3):
        a = list(p)
        b = list(p)
        a[i] += step
        b[i] -= step
        grad = (potential(*a) - potential(*b)) / (2 * step)
        # central difference over 1 m: truncation ~1e-12 relative, rounding ~1e-9 m/s^2
        assert g[i] == pytest.approx(-grad, abs=1e-7)
