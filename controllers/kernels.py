"""Compiled forms of the built-in controllers' per-sample steps (numba), bit for bit the same
numbers as their Python forms (``AfodstControl.step_python``, ``PidControl.step_python``),
which stay the readable reference and run where numba is missing.

Why compiled: AFODST's step is ~400 float operations and ~45 ``exp``/``pow`` calls; as Python
it costs ~30 us warm and ~40-50 us inside the loop (MuJoCo's steps between samples evict the
interpreter from the caches), a third of a bare lab sample (docs/speed.md). No library offers
these laws; numba compiles the plain loops below (cached on disk).

Bitwise rules, each checked by ``tests/test_compiled_controllers.py`` on random inputs and on
whole runs:

* the same expressions in the same order (one IEEE rounding per operation; numba fuses no
  multiply-add without ``fastmath``);
* squares are ``d ** two`` with ``two`` = 2.0 read from the constants at run time: Python's
  ``d ** 2.0`` calls the C library's ``pow``, which differs from ``d * d`` in the last bit for
  ~0.1 % of inputs, and a literal 2.0 lets LLVM fold ``pow`` into ``d * d``;
* ``exp``, ``tanh``, ``copysign`` and non-integer powers call the same C library as Python.

State and constants are flat float64 arrays; the index names below give their layout.
"""

from __future__ import annotations

import importlib.util
import math

# Compiled on first need (``twin.plant.fused.warm_up``, which also holds the numba helper);
# until then these are their Python source. controllers imports no twin module, so the
# swap is done from there.
COMPILED = importlib.util.find_spec("numba") is not None
NAMES = ("_gauss5", "_member3", "_allocation", "_observer", "_virtual_speeds", "_currents",
         "afodst_step", "pid_step")           # callees first
_PYTHON: dict = {}


def njit(numba, fn):
    """numba's ``njit`` of ``fn``, cached on disk (next to its file, or in the user's cache
    directory where the package cannot be written; without either, compiled per process)."""
    try:
        return numba.njit(cache=True)(fn)
    except RuntimeError:            # pragma: no cover  (no cache location: numba's message)
        return numba.njit(fn)


def jit_all(numba, module_globals: dict, names: tuple[str, ...], python: dict) -> None:
    """Replace the module's functions ``names`` by their numba dispatchers (``python`` keeps
    the Python forms): a compiled caller then finds its callees compiled."""
    for name in names:
        python.setdefault(name, module_globals[name])
        module_globals[name] = njit(numba, python[name])


def compile_all(numba) -> None:
    """Swap in the compiled forms (once; see ``twin.plant.fused.warm_up``)."""
    jit_all(numba, globals(), NAMES, _PYTHON)


# ------------------------------------------------------------------ AFODST state layout
ZH = 0             # observer zhat[i][j] at ZH + 2 i + j (angle, speed)
ZH_SET = 4         # 1 once zhat is initialised (first sample)
PSI = 5            # observer psi[i][channel][unit] at PSI + 12 i + 6 channel + unit
OBS_E = 29         # observer e[i][j] at OBS_E + 2 i + j
FAULT = 33         # observer fault[i][j] at FAULT + 2 i + j
IND = 37           # fault indicators (2)
PSI1 = 39          # DSC step-1 RBF weights (5)
PSI2 = 44          # DSC step-2 RBF weights psi2[i][unit] at PSI2 + 5 i + unit
ZBAR = 54          # DSC filtered speed references (2)
ZBAR_SET = 56      # 1 once zbar is initialised
DSC_E1 = 57
DSC_X = 58
DSC_E2 = 59        # (2)
Z3D = 61           # (2)
MP0 = 63           # s_m(0) of the "follow" split
MP0_SET = 64
MU = 65
ETA = 66           # eta_hat (2)
ETA_NUM = 68       # (2)
ETA_DEN = 70       # (2)
U_PREV = 72        # the measured currents of the last sample (2)
U_PREV_SET = 74
CANNOT = 75        # the "follow" gate's latch
AFODST_STATE = 76

# ------------------------------------------------------------------ AFODST constants layout
AFODST_CONSTANTS = (
    # observer (controllers/observer.py)
    "ts", "a1", "a2", "d1", "d2", "t1", "t2", "pw", "kt_j", "load_j",
    "w00", "w01", "w10", "w11", "g1", "g2", "phi01", "phi11", "gam00", "gam01", "gam11",
    "o_scale", "o_k", "o_c1", "o_c2", "o_c3", "o_c4", "o_c5", "tau", "band",
    # DSC step 1 (controllers/dsc.py)
    "f_ref", "alpha1", "sigma1", "eta1", "boundary", "k1", "rho1", "z",
    "r1_scale", "r1_k", "r1_c1", "r1_c2", "r1_c3", "r1_c4", "r1_c5", "follow", "k_cm",
    # DSC step 2
    "w", "lim", "lim_e", "k2", "rho2", "b1", "b2", "b3", "theta_f", "filter_a", "sigma2",
    "eta2", "chi_a", "chi_b", "chi_c", "r2_scale", "r2_k", "r2_c1", "r2_c2", "r2_c3",
    "r2_c4", "r2_c5",
    # AFODST: allocation, compensation weights, the "follow" gate
    "indicator_ref", "rule", "w_band", "w_b1", "w_a", "w_floor", "gate_lo", "gate_hi",
    # the fuzzy allocation's tables (controllers/allocation.py)
    "l11", "l12", "l13", "l21", "l22", "l23", "l31", "l32", "l33", "s_c1", "s_c2", "s_c3",
    "s_width", "at0_1", "at0_2", "at0_3", "mu_equal",
    "two",
)
_C = {name: i for i, name in enumerate(AFODST_CONSTANTS)}
(C_TS, C_A1, C_A2, C_D1, C_D2, C_T1, C_T2, C_PW, C_KTJ, C_LOADJ, C_W00, C_W01, C_W10, C_W11,
 C_G1, C_G2, C_PHI01, C_PHI11, C_GAM00, C_GAM01, C_GAM11, C_OS, C_OK, C_OC1, C_OC2, C_OC3,
 C_OC4, C_OC5, C_TAU, C_BAND, C_FREF, C_ALPHA1, C_SIGMA1, C_ETA1, C_BOUNDARY, C_K1, C_RHO1,
 C_Z, C_R1S, C_R1K, C_R1C1, C_R1C2, C_R1C3, C_R1C4, C_R1C5, C_FOLLOW, C_KCM, C_W, C_LIM,
 C_LIME, C_K2, C_RHO2, C_B1, C_B2, C_B3, C_THETAF, C_FILTA, C_SIGMA2, C_ETA2, C_CHIA, C_CHIB,
 C_CHIC, C_R2S, C_R2K, C_R2C1, C_R2C2, C_R2C3, C_R2C4, C_R2C5, C_INDREF, C_RULE, C_WBAND,
 C_WB1, C_WA, C_WFLOOR, C_GLO, C_GHI, C_L11, C_L12, C_L13, C_L21, C_L22, C_L23, C_L31, C_L32,
 C_L33, C_SC1, C_SC2, C_SC3, C_SW, C_AT1, C_AT2, C_AT3, C_MUEQ, C_TWO) = range(len(_C))
RULE_CODES = {"full": 0.0, "share": 1.0, "efficiency": 2.0}
# telemetry row: fault_indicator (2), allocation_mu, fault_estimate (2), efficiency_estimate
# (2), speed_estimate (2), speed_reference (2), speed_tracking_error (2)
AFODST_TELEMETRY = 13


def _gauss5(xn, rk, c1, c2, c3, c4, c5, two):
    """The five Gaussians exp(rk (xn - c_j)^2) of a normalized input (GaussianRBF)."""
    return (math.exp(rk * (xn - c1) ** two), math.exp(rk * (xn - c2) ** two),
            math.exp(rk * (xn - c3) ** two), math.exp(rk * (xn - c4) ** two),
            math.exp(rk * (xn - c5) ** two))


def _member3(x, c):
    """allocation._memberships: the three Gaussian memberships of a normalized indicator."""
    two = c[C_TWO]
    x = 0.0 if x < 0.0 else x
    c3 = c[C_SC3]
    x = c3 if c3 < x else x
    w = c[C_SW]
    return (math.exp(-0.5 * ((x - c[C_SC1]) / w) ** two),
            math.exp(-0.5 * ((x - c[C_SC2]) / w) ** two),
            math.exp(-0.5 * ((x - c3) / w) ** two))


def _allocation(i1, i2, c):
    """allocation.allocation: the left EMA's share mu."""
    ref = c[C_INDREF]
    base = i2 if i2 < i1 else i1
    x1, x2 = (i1 - base) / ref, (i2 - base) / ref
    if x1 == 0.0 and x2 == 0.0:
        return c[C_MUEQ]
    if x1 == 0.0:
        a1, a2, a3 = c[C_AT1], c[C_AT2], c[C_AT3]
    else:
        a1, a2, a3 = _member3(x1, c)
    if x2 == 0.0:
        b1, b2, b3 = c[C_AT1], c[C_AT2], c[C_AT3]
    else:
        b1, b2, b3 = _member3(x2, c)
    w11, w12, w13 = a1 * b1, a1 * b2, a1 * b3
    w21, w22, w23 = a2 * b1, a2 * b2, a2 * b3
    w31, w32, w33 = a3 * b1, a3 * b2, a3 * b3
    num = (0.0 + c[C_L11] * w11 + c[C_L12] * w12 + c[C_L13] * w13 + c[C_L21] * w21
           + c[C_L22] * w22 + c[C_L23] * w23 + c[C_L31] * w31 + c[C_L32] * w32
           + c[C_L33] * w33)
    den = 0.0 + w11 + w12 + w13 + w21 + w22 + w23 + w31 + w32 + w33
    mu = num / den
    mu = 0.0 if mu < 0.0 else mu
    return 1.0 if 1.0 < mu else mu


def _observer(s, c, rows):
    """FaultObserver.update_of on rows 1 (angle), 2 (speed), 6 (current), 5 (EMA force)."""
    ts, a1, a2, d1, d2 = c[C_TS], c[C_A1], c[C_A2], c[C_D1], c[C_D2]
    t1, t2, pw, kt_j, load_j = c[C_T1], c[C_T2], c[C_PW], c[C_KTJ], c[C_LOADJ]
    w00, w01, w10, w11, g1, g2 = c[C_W00], c[C_W01], c[C_W10], c[C_W11], c[C_G1], c[C_G2]
    phi01, phi11, gam00, gam01, gam11 = (c[C_PHI01], c[C_PHI11], c[C_GAM00], c[C_GAM01],
                                         c[C_GAM11])
    rscale, rk = c[C_OS], c[C_OK]
    c1, c2, c3, c4, c5 = c[C_OC1], c[C_OC2], c[C_OC3], c[C_OC4], c[C_OC5]
    tau, band, two = c[C_TAU], c[C_BAND], c[C_TWO]
    if s[ZH_SET] == 0.0:
        for i in range(2):
            s[ZH + 2 * i] = rows[1, i]
            s[ZH + 2 * i + 1] = rows[2, i]
        s[ZH_SET] = 1.0
    for i in range(2):
        z1, z2 = rows[1, i], rows[2, i]
        zh1, zh2 = s[ZH + 2 * i], s[ZH + 2 * i + 1]
        e1, e2 = zh1 - z1, zh2 - z2
        chi1 = math.copysign(abs(e1) ** pw + t1, e1) if e1 != 0.0 else 0.0
        chi2 = math.copysign(abs(e2) ** pw + t2, e2) if e2 != 0.0 else 0.0
        r1, r2, r3, r4, r5 = _gauss5(z2 / rscale, rk, c1, c2, c3, c4, c5, two)
        j = PSI + 12 * i
        p0, p1, p2, p3, p4, p5 = s[j], s[j + 1], s[j + 2], s[j + 3], s[j + 4], s[j + 5]
        q0, q1, q2, q3, q4, q5 = (s[j + 6], s[j + 7], s[j + 8], s[j + 9], s[j + 10],
                                  s[j + 11])
        comp1 = 0.0 + p0 + p1 * r1 + p2 * r2 + p3 * r3 + p4 * r4 + p5 * r5
        comp2 = 0.0 + q0 + q1 * r1 + q2 * r2 + q3 * r3 + q4 * r4 + q5 * r5
        corr1, corr2 = d1 * chi1 + comp1, d2 * chi2 + comp2
        f2 = -(a2 * e2 + corr2)
        s[FAULT + 2 * i] = -(a1 * e1 + corr1)
        s[FAULT + 2 * i + 1] = f2
        v1 = -a1 * e1 - corr1
        v2 = kt_j * rows[6, i] - load_j * rows[5, i] - a2 * e2 - corr2
        s[ZH + 2 * i] = zh1 + phi01 * zh2 + gam00 * v1 + gam01 * v2
        s[ZH + 2 * i + 1] = phi11 * zh2 + gam11 * v2
        ew1 = (e1 * w00 + e2 * w10) * ts * g1
        ew2 = (e1 * w01 + e2 * w11) * ts * g2
        s[j], s[j + 1], s[j + 2] = p0 + ew1, p1 + r1 * ew1, p2 + r2 * ew1
        s[j + 3], s[j + 4], s[j + 5] = p3 + r3 * ew1, p4 + r4 * ew1, p5 + r5 * ew1
        s[j + 6], s[j + 7], s[j + 8] = q0 + ew2, q1 + r1 * ew2, q2 + r2 * ew2
        s[j + 9], s[j + 10], s[j + 11] = q3 + r3 * ew2, q4 + r4 * ew2, q5 + r5 * ew2
        s[OBS_E + 2 * i] = e1
        s[OBS_E + 2 * i + 1] = e2
        if tau > 0:
            excess = abs(f2) - band if band != 0.0 else abs(f2)
            s[IND + i] += ts * ((excess if excess > 0 else 0.0) - s[IND + i] / tau)
        else:
            s[IND + i] -= ts * f2


def _virtual_speeds(s, c, d_f, v0, v1, mu, p0, p1, health, weak):
    """DynamicSurface.virtual_speeds (the "follow" terms only with ``c[C_FOLLOW]``)."""
    f_ref, alpha1, sigma1, eta1 = c[C_FREF], c[C_ALPHA1], c[C_SIGMA1], c[C_ETA1]
    boundary, k, rho, z, two = c[C_BOUNDARY], c[C_K1], c[C_RHO1], c[C_Z], c[C_TWO]
    e1 = d_f - f_ref
    rscale, rk = c[C_R1S], c[C_R1K]
    r1, r2, r3, r4, r5 = _gauss5(e1 / rscale, rk, c[C_R1C1], c[C_R1C2], c[C_R1C3], c[C_R1C4],
                                 c[C_R1C5], two)
    q1, q2, q3, q4, q5 = s[PSI1], s[PSI1 + 1], s[PSI1 + 2], s[PSI1 + 3], s[PSI1 + 4]
    adapt = 0.0 + q1 * r1 + q2 * r2 + q3 * r3 + q4 * r4 + q5 * r5
    if boundary > 0:
        sg = math.tanh(e1 / boundary)
    else:
        sg = 1.0 if e1 > 0 else (-1.0 if e1 < 0 else 0.0)
    x = (v0 - v1) + 2.0 * alpha1 * (-sigma1 * e1 - adapt - eta1 * sg)
    s[PSI1] = q1 + k * (e1 * r1 - rho * q1)
    s[PSI1 + 1] = q2 + k * (e1 * r2 - rho * q2)
    s[PSI1 + 2] = q3 + k * (e1 * r3 - rho * q3)
    s[PSI1 + 3] = q4 + k * (e1 * r4 - rho * q4)
    s[PSI1 + 4] = q5 + k * (e1 * r5 - rho * q5)
    s[DSC_E1], s[DSC_X] = e1, x
    if c[C_FOLLOW] == 0.0:
        s[Z3D] = mu * x / z
        s[Z3D + 1] = (mu - 1.0) * x / z
    else:
        h = 0.0 if health < 0.0 else health
        h = 1.0 if 1.0 < h else h
        cm = 0.0
        k_cm = c[C_KCM]
        if k_cm > 0:
            s_m = 0.5 * (p0 + p1)
            if s[MP0_SET] == 0.0:
                s[MP0] = s_m
                s[MP0_SET] = 1.0
            cm = h * k_cm * (s_m - s[MP0])
        common = (1.0 - h) * (v0 if weak == 0 else v1) - cm
        s[Z3D] = (mu * x + common) / z
        s[Z3D + 1] = ((mu - 1.0) * x + common) / z


def _currents(s, c, rows, fc0, fc1, out):
    """DynamicSurface.currents_of on rows 2 (speed) and 5 (EMA force), with the fault
    compensation (fc0, fc1)."""
    if s[ZBAR_SET] == 0.0:
        s[ZBAR], s[ZBAR + 1] = s[Z3D], s[Z3D + 1]
        s[ZBAR_SET] = 1.0
    w, lim, lim_e, k2, rho2 = c[C_W], c[C_LIM], c[C_LIME], c[C_K2], c[C_RHO2]
    b1, b2, b3, theta_f, filter_a = c[C_B1], c[C_B2], c[C_B3], c[C_THETAF], c[C_FILTA]
    boundary, sigma2, eta2 = c[C_BOUNDARY], c[C_SIGMA2], c[C_ETA2]
    chi_a, chi_b, chi_c, two = c[C_CHIA], c[C_CHIB], c[C_CHIC], c[C_TWO]
    rscale, rk = c[C_R2S], c[C_R2K]
    c1, c2, c3, c4, c5 = c[C_R2C1], c[C_R2C2], c[C_R2C3], c[C_R2C4], c[C_R2C5]
    for i in range(2):
        fc = fc0 if i == 0 else fc1
        z3, zbar, z3d = rows[2, i], s[ZBAR + i], s[Z3D + i]
        zbar_dot = (z3d - zbar) / theta_f
        e2 = z3 - zbar
        e2c = -lim_e if -lim_e > e2 else e2
        e2c = lim_e if lim_e < e2c else e2c
        gam = 1.0 / (w * w - e2c * e2c)
        gp1 = gam + 1.0
        r1, r2, r3, r4, r5 = _gauss5(e2 / rscale, rk, c1, c2, c3, c4, c5, two)
        j = PSI2 + 5 * i
        p1, p2, p3, p4, p5 = s[j], s[j + 1], s[j + 2], s[j + 3], s[j + 4]
        adapt = 0.0 + p1 * r1 + p2 * r2 + p3 * r3 + p4 * r4 + p5 * r5
        sv = gp1 * e2
        if boundary > 0:
            sg = math.tanh(sv / boundary)
        else:
            sg = 1.0 if sv > 0 else (-1.0 if sv < 0 else 0.0)
        v = (b2 * z3 + b3 * rows[5, i] - eta2 * sg
             - adapt - sigma2 * e2 + fc
             - (chi_a + gam * chi_b + gam * gam * chi_c) * e2 / gp1 + zbar_dot)
        u = v / b1
        le = 0.0 if (abs(u) >= lim and u * e2 < 0) else e2 * gp1
        s[j] = p1 + k2 * (le * r1 - rho2 * p1)
        s[j + 1] = p2 + k2 * (le * r2 - rho2 * p2)
        s[j + 2] = p3 + k2 * (le * r3 - rho2 * p3)
        s[j + 3] = p4 + k2 * (le * r4 - rho2 * p4)
        s[j + 4] = p5 + k2 * (le * r5 - rho2 * p5)
        s[ZBAR + i] = zbar + filter_a * (z3d - zbar)
        s[DSC_E2 + i] = e2
        u = -lim if -lim > u else u
        out[i] = lim if lim < u else u


def afodst_step(s, c, rows, out, tel):
    """AfodstControl.step_python: state ``s``, constants ``c``, the measurement ``rows``
    (7, 2; Measurements field order), currents into ``out`` (2,), the telemetry row ``tel``
    (13,)."""
    _observer(s, c, rows)
    mu = _allocation(s[IND], s[IND + 1], c)
    s[MU] = mu
    d_f = rows[0, 0] - rows[0, 1]
    if c[C_FOLLOW] == 0.0:
        _virtual_speeds(s, c, d_f, rows[4, 0], rows[4, 1], mu, 0.0, 0.0, 1.0, 0)
    else:
        e1, e2 = s[ETA], s[ETA + 1]
        weakest = e1 if e1 < e2 else e2
        if weakest <= c[C_GLO]:
            s[CANNOT] = 1.0
        elif weakest >= c[C_GHI]:
            s[CANNOT] = 0.0
        health = 0.0 if s[CANNOT] != 0.0 else 1.0
        _virtual_speeds(s, c, d_f, rows[4, 0], rows[4, 1], mu, rows[3, 0], rows[3, 1],
                        health, 0 if e1 < e2 else 1)
    f0, f1 = s[FAULT + 1], s[FAULT + 3]
    # the compensation weights (AfodstControl._weights_of)
    rule = c[C_RULE]
    band, b1, a, ef = c[C_WBAND], c[C_WB1], c[C_WA], c[C_WFLOOR]
    if rule == 0.0:
        w1, w2 = 1.0, 1.0
    elif rule == 1.0 or not band > 0:
        s1, s2 = 2.0 * mu, 2.0 * (1.0 - mu)
        w1 = s1 if s1 < 1.0 else 1.0
        w2 = s2 if s2 < 1.0 else 1.0
    else:
        if s[U_PREV_SET] == 0.0:          # the current held over the last sample
            s[U_PREV], s[U_PREV + 1] = rows[6, 0], rows[6, 1]
        floor = band * band / b1
        w1, w2 = 1.0, 1.0
        for i in range(2):
            f = f0 if i == 0 else f1
            fx = f if abs(f) > band else 0.0
            u, num, den = s[U_PREV + i], s[ETA_NUM + i], s[ETA_DEN + i]
            num = num + a * (fx * u - num)
            den = den + a * (b1 * u * u - den)
            s[ETA_NUM + i], s[ETA_DEN + i] = num, den
            eta = 1.0 + num / (den + floor)
            eta = 0.0 if eta < 0.0 else eta
            eta = 1.0 if 1.0 < eta else eta
            s[ETA + i] = eta
            q = eta / ef
            if i == 0:
                w1 = q if q < 1.0 else 1.0
            else:
                w2 = q if q < 1.0 else 1.0
        s[U_PREV], s[U_PREV + 1] = rows[6, 0], rows[6, 1]
        s[U_PREV_SET] = 1.0
    _currents(s, c, rows, -w1 * f0, -w2 * f1, out)
    tel[0], tel[1] = s[IND], s[IND + 1]
    tel[2] = mu
    tel[3], tel[4] = f0, f1
    tel[5], tel[6] = s[ETA], s[ETA + 1]
    tel[7], tel[8] = s[ZH + 1], s[ZH + 3]
    tel[9], tel[10] = s[ZBAR], s[ZBAR + 1]
    tel[11], tel[12] = s[DSC_E2], s[DSC_E2 + 1]


# ------------------------------------------------------------------ PID
PID_STATE = 6      # int_tension, prev_error, prev_error set, d_filt, int_speed (2)


def pid_step(s, c, rows, out):
    """PidControl.step_python: state ``s`` (PID_STATE,), constants ``c`` (PidControl._k),
    the measurement ``rows`` (7, 2), currents into ``out`` (2,)."""
    f_ref, ts, d_gain, kp_t, ki_t, kd_t, lim, ff, kp, ki = (c[0], c[1], c[2], c[3], c[4],
                                                            c[5], c[6], c[7], c[8], c[9])
    e = (rows[0, 0] - rows[0, 1]) - f_ref
    de = 0.0 if s[2] == 0.0 else (e - s[1]) / ts
    s[1], s[2] = e, 1.0
    s[3] += d_gain * (de - s[3])
    s[0] += e * ts
    v = kp_t * e + ki_t * s[0] + kd_t * s[3]
    for i in range(2):
        err = (v if i else -v) - rows[2, i]
        i_cmd = ff * rows[5, i] + kp * err + ki * s[4 + i]
        if abs(i_cmd) >= lim:
            i_cmd = lim if i_cmd > 0 else -lim
            if err * i_cmd < 0:
                s[4 + i] += err * ts
        else:
            s[4 + i] += err * ts
        out[i] = i_cmd


def python_forms() -> dict:
    """The functions as Python (their source, uncompiled), for tests."""
    g = globals()
    return {name: _PYTHON.get(name, g[name]) for name in NAMES}
