#!/usr/bin/env python3
"""Independent cross-check of `mrasweep linearise` at one operating point (numpy only).

Operating point: paper-working, T_r law off, no voltage offsets, nominal parameters, omega_m* = 50 rad/s
mechanical, load 2.5238 N m (the four-quadrant drive of tests/linearise.rs). Four cases:
inverter.delay_samples in {0, 1} x observer.comp_fade_w_rad_s in {0 (corner fade), -1 (fade rule)}.

The model is written from docs/method.md (section numbers below are that file's), the assumption
table of docs/guide.md ("guide") and `mrasweep params`; no source or shader was read (written
2026-12-24 by a reviewer who had not seen the code). The initial guess of the fixed point is
analytic (steady state of the ideal drive). The tool's verdicts compared against are constants copied
from `mrasweep linearise --json` when this was written, or, with `--tool PATH`, what that binary's
`linearise --json` says now (tests/linearise.rs runs it so against the built binary); the fade-rule
fixed point is compared with the last row of `mrasweep sim --trace-every 1`, a constant.

Usage: python3 tests/independent/fade_band_delay.py [--tool target/release/mrasweep]

Exit status: 0 when, in all four cases, (a) the verdict (rho < 1 stable, else unstable) agrees,
(b) the dominant eigenvalue agrees within TOL_EIG = 1e-6 (absolute) and the state leading its mode
(relative to the scales at the fixed point, §11.2) is the same; (c) the fade-rule fixed point must
agree with the tool's simulated end state within 1e-5 of each quantity's scale, and the corner-fade
fixed point's distance to the fade top with the tool's reported kink margin within 1e-9.
Why 1e-6: both Jacobians are central differences at 1e-6 of the state scales (§11.2), whose truncation
error is ~1e-12 and rounding error ~1e-10 relative, and the dominant eigenvalue is simple (isolated by
>0.1 from the rest in the unstable cases, by 2e-4 in the stable ones), so two models of the *same*
map agree to ~1e-8; 1e-6 is 100x that and still 900x smaller than the stable cases' margin 1 - rho =
9.1e-4, so it cannot pass a different verdict. A modelling difference of the sort found while building
this (a PI discretised the other way, §4 gap) moves the dominant eigenvalue by 5e-4 and fails it: the
check is meant to say "the same map", not "about the same physics". The looser engineering answer
(the documented model without the two calibrated choices, see DOC_FIRST_GUESS) is printed too.
"""
import json
import subprocess
import sys
import numpy as np

# ================================================================ parameters (`mrasweep params`, §1, §4)
RS, RR, LS, LR, LM = 4.37, 3.56, 0.319, 0.319, 0.297     # §1 the seed machine, corrected (plant = nominal)
P = 2.0                                                  # §1 pole pairs
J, BF = 0.005, 0.001                                     # §1 assumed inertia, friction
TS = 1e-4                                                # §1 T_s
TR = LR / RR                                             # plant T_r (rotor at commissioning temperature)
TR_HAT = LR / RR                                         # nominal.t_r_hat0_s; trid.method=off -> frozen
SIG = 1 - LM**2 / (LS * LR)                              # §1 sigma
SLS = SIG * LS                                           # sigma L_s
R_SIGMA = RS + (LM / LR) ** 2 * RR                       # guide table: R_sigma = R_s + (L_m/L_r)^2 R_r
PSI_REF = 0.45                                           # controller.psi_r_ref_wb
I_M_REF = PSI_REF / LM                                   # §4 i_sM* = psi_r*/L_m (no injection)
I_T_MAX = 6.0                                            # controller.i_t_max_a
U_MAX = 311.0 / np.sqrt(3)                               # §1 ideal inverter |u_s| <= u_dc/sqrt3
W_CC = 2 * np.pi * 200.0                                 # controller.current_bw_hz
KP_C, KI_C = W_CC * SLS, W_CC * R_SIGMA                  # §4 current PIs by pole-zero cancellation
W_N = 2 * np.pi * 5.0                                    # controller.speed_bw_hz
K_T = 1.5 * P * (LM / LR) * PSI_REF                      # §4 k_t = 1.5 p (L_m/L_r) psi_r*
KP_W = 2 * W_N * J / K_T                                 # §4 double pole at -w_n on J dw/dt = k_t i_T
KI_W = W_N**2 * J / K_T                                  #    (ASSUMED: B left out of the design)
T1 = 0.004                                               # observer.neuron_t1
A_N = 1 - 2 * T1                                         # §3.1 neuron H(z) = (z-1)/(z-a), a = 1 - 2 t1
W_C = -np.log(A_N) / TS                                  # §3.1 corner 80.32 rad/s
N_CHAIN = 2                                              # §3.4 n = 2 neurons
# §3.4 pole rule (paper-working: speed_pole_auto): a <= 13 w_c/(16 n) + 1/(2 T_r0), rounded down, >= w_n
A_POLE = max(np.floor(13 * W_C / (16 * N_CHAIN) + 1 / (2 * TR_HAT)), W_N)   # 38
KP_M = 2 * A_POLE - 1 / TR_HAT                           # §3.4 K_p = 2a - 1/T_r0 (64.8401, as `sim` prints)
KI_M = A_POLE**2                                         # §3.4 K_i = a^2 (1444)
W_REF, T_LOAD = 50.0, 2.5238                             # the scenario's final reference and load


def fade_w0(fade):
    """§3.2 fade start w_0: 0 -> the corner w_c; -1 -> §11.5 fade rule: top of the fade (1.5 w_0) at
    w_1, where K_p g = 1 with g = n w_c/(w^2 + w_c^2): w_1^2 = n K_p w_c - w_c^2 (63.0 rad/s)."""
    if fade == 0:
        return W_C
    w1 = np.sqrt(N_CHAIN * KP_M * W_C - W_C**2)
    return np.floor(w1 / 1.5)   # GAP: rounding not stated; §11.5 and tests/linearise.rs say w_0 = 41 (exact 41.98)


def cross(a, b):
    """a x b = a_alpha b_beta - a_beta b_alpha (complex numbers are alpha-beta vectors)."""
    return a.real * b.imag - a.imag * b.real


def comp_factor(w_f, w0):
    """§3.2: C(theta) = (1 - t1) - j t1 cot(theta/2) at theta = w_f T_s (cot by its Laurent series for
    |theta/2| < 0.25), faded b = clamp((|w_f| - w_0)/(0.5 w_0), 0, 1), C_b = 1 + b (C - 1); returns C_b^2."""
    h = w_f * TS / 2
    cot = (1 / h - h / 3 - h**3 / 45 - 2 * h**5 / 945 - h**7 / 4725) if abs(h) < 0.25 else 1 / np.tan(h)
    C = (1 - T1) - 1j * T1 * cot
    b = min(max((abs(w_f) - w0) / (0.5 * w0), 0.0), 1.0)
    Cb = 1 + b * (C - 1)
    return Cb * Cb


def phi1(x):
    return np.expm1(x) / x if abs(x) > 1e-8 else 1 + x / 2 + x * x / 6


# ================================================================ plant, §1: T-model, RK4, u and T_L held
def plant_deriv(i, psi, w, u):
    dpsi = (LM / TR) * i - psi / TR + 1j * P * w * psi                 # dpsi_r/dt
    di = (u - RS * i - (LM / LR) * dpsi) / SLS                        # di_s/dt
    te = 1.5 * P * (LM / LR) * cross(psi, i)                          # T_e
    return di, dpsi, (te - T_LOAD - BF * w) / J                       # J dw/dt = T_e - T_L - B w


def plant_rk4(i, psi, w, u, h=TS):                                     # sim.plant_substeps = 1
    k1 = plant_deriv(i, psi, w, u)
    k2 = plant_deriv(i + h / 2 * k1[0], psi + h / 2 * k1[1], w + h / 2 * k1[2], u)
    k3 = plant_deriv(i + h / 2 * k2[0], psi + h / 2 * k2[1], w + h / 2 * k2[2], u)
    k4 = plant_deriv(i + h * k3[0], psi + h * k3[1], w + h * k3[2], u)
    f = lambda n: (k1[n] + 2 * k2[n] + 2 * k3[n] + k4[n]) * h / 6
    return i + f(0), psi + f(1), w + f(2)


# ================================================================ one sample k -> k+1
class Opts:
    def __init__(self, delay, fade, doc_first_guess=False):
        self.delay, self.fade = delay, fade
        # the two choices the documentation leaves open and that were settled by matching the tool's
        # spectrum (see GAPS 1, 2 in the report); doc_first_guess = what was written before comparing
        self.pi_backward = not doc_first_guess   # every PI: I_k = I_{k-1} + K_i T_s e_k, out = K_p e_k + I_k
        self.emf_with_slip = not doc_first_guess  # u_q feed-forward emf w_s (L_m/L_r)|psi_hat| (else w_e_hat)


def step(s, o):
    s = dict(s)
    w0 = fade_w0(o.fade)
    i_k = s['i']                                  # §2: ideal current sensors, sampled at the start of sample k
    i_mean = 0.5 * (s['i_prev'] + i_k)            # §3.1, §3.3: trapezoidal mean of the currents at k-1 and k
    # §3.2: w_f "the current-model flux's rotation rate from the previous sample": w_e_hat, psi_hat and the
    # current as they stand when sample k begins (GAP 3: which current; i_{k-1} fits, i_k or the mean does not)
    psi_old = s['cm']
    wf = s['we'] + (LM / TR_HAT) * cross(psi_old, s['i_prev']) / max(abs(psi_old) ** 2, (0.1 * PSI_REF) ** 2)
    # §3.1 voltage model, neuron chain: at k it integrates sample k-1 (the voltage applied over it, §2.2)
    e = s['u_prev'] - RS * i_mean
    z1 = e - s['y1']                              # neuron 1: z = d - y, y <- y + 2 t1 (d - y)
    s['y1'] = s['y1'] + 2 * T1 * (e - s['y1'])
    out = s['D'] + TS * z1                        # integrator x <- x + T_s z1, then neuron 2 on x:
    s['D'] = A_N * out                            #   out = x - y2, with the gauge D = x - y2, y2 = 0 (§11.1)
    # §3.3 current model, exact for inputs held: psi <- e^{aT} psi + T phi1(aT)(L_m/T_r) i_mean, a = -1/T_r + j w_e_hat
    a = -1 / TR_HAT + 1j * s['we']                # w_e_hat of the previous sample
    psi_hat = np.exp(a * TS) * psi_old + TS * phi1(a * TS) * (LM / TR_HAT) * i_mean
    s['cm'] = psi_hat
    psi_sc = comp_factor(wf, w0) * out            # §3.2 psi_s,c = C_b^2 z2
    psi_v = (LR / LM) * (psi_sc - SLS * i_k)      # §3.1 psi_r = (L_r/L_m)(psi_s - sigma L_s i_s), i at k (GAP 4)
    # §3.4 e_1 = psi_hat x psi_v / (|psi_hat||psi_v|); w_e_hat = (K_p + K_i/s) e_1
    e1 = cross(psi_hat, psi_v) / (abs(psi_hat) * abs(psi_v))
    s['mI'] += KI_M * TS * e1
    s['we'] = KP_M * e1 + s['mI']
    # §4 controller, rotor-flux oriented on the observer's current-model flux (this sample's)
    rot = psi_hat / abs(psi_hat)
    idq = i_k / rot
    err = W_REF - s['we'] / P                     # speed PI on w_m_hat = w_e_hat / p
    sI_new = s['sI'] + KI_W * TS * err
    it_un = KP_W * err + (sI_new if o.pi_backward else s['sI'])
    it_ref = min(max(it_un, -I_T_MAX), I_T_MAX)
    if it_un == it_ref or np.sign(err) != np.sign(it_un):   # §4 clamping anti-windup
        s['sI'] = sI_new
    # §3.2/§2.2 "the controller's slip" (L_m/T_r) i_q/|psi_hat| (|psi_hat|^2 floored), w_s = w_e_hat + slip
    ws = s['we'] + (LM / TR_HAT) * idq.imag * abs(psi_hat) / max(abs(psi_hat) ** 2, (0.1 * PSI_REF) ** 2)
    ed, eq = I_M_REF - idq.real, it_ref - idq.imag
    dI_new, qI_new = s['dI'] + KI_C * TS * ed, s['qI'] + KI_C * TS * eq
    vd = KP_C * ed + (dI_new if o.pi_backward else s['dI'])
    vq = KP_C * eq + (qI_new if o.pi_backward else s['qI'])
    # §4 "decoupling feed-forward" (GAP 2: its terms are not written anywhere): the rotating-frame
    # cross-coupling on the measured currents and the rotor emf on |psi_hat|
    emf_w = ws if o.emf_with_slip else s['we']
    udq = complex(vd - ws * SLS * idq.imag, vq + ws * SLS * idq.real + emf_w * (LM / LR) * abs(psi_hat))
    if abs(udq) > U_MAX:                          # §1 voltage limit; §4 integrators frozen while it limits
        udq *= U_MAX / abs(udq)
    else:
        s['dI'], s['qI'] = dI_new, qI_new
    if o.delay:                                   # §2.2 controller.delay_comp: rotate by 1.5 w_s T_s
        udq *= np.exp(1j * 1.5 * ws * TS)
    u_ab = udq * rot
    if o.delay:                                   # §2.2: computed at k, applied over [k+1, k+2]
        applied, s['pending'] = s['pending'], u_ab
    else:
        applied = u_ab
    s['i'], s['psi'], s['w'] = plant_rk4(i_k, s['psi'], s['w'], applied)
    s['u_prev'], s['i_prev'] = applied, i_k       # §2.2 the observer is fed what was applied; §11.1 delayed samples
    s['_psi_v'], s['_wf'], s['_applied'] = psi_v, wf, applied
    return s


# ================================================================ §11.1 coordinates in the psi_hat frame
def vec_names(o):
    return ['x.i_s', 'x.psi_r', 'vm.n1.y', 'vm.x-y2', 'u_meas_prev', 'i_meas_prev'] + (['inverter.pending'] if o.delay else [])


KEYS = {'x.i_s': 'i', 'x.psi_r': 'psi', 'vm.n1.y': 'y1', 'vm.x-y2': 'D', 'u_meas_prev': 'u_prev',
        'i_meas_prev': 'i_prev', 'inverter.pending': 'pending'}
SCALARS = [('cm.|psi|', 'cm'), ('x.w_m', 'w'), ('mras.integral', 'mI'), ('mras.w_e_hat', 'we'),
           ('ctl.speed_pi.integral', 'sI'), ('ctl.m_pi.integral', 'dI'), ('ctl.t_pi.integral', 'qI')]


def names(o):
    n = []
    for v in vec_names(o):
        n += [v + '.d', v + '.q']
    return n + [a for a, _ in SCALARS]


def to_z(s, o):
    rot = s['cm'] / abs(s['cm'])                  # the frame is psi_hat's angle; psi_hat gives its magnitude only
    z = []
    for v in vec_names(o):
        c = s[KEYS[v]] / rot
        z += [c.real, c.imag]
    return np.array(z + [abs(s['cm'])] + [s[k] for _, k in SCALARS[1:]])


def from_z(z, o):
    s, k = {'pending': 0j}, 0
    for v in vec_names(o):
        s[KEYS[v]] = complex(z[k], z[k + 1])
        k += 2
    s['cm'] = complex(z[k], 0.0)
    for (_, key), val in zip(SCALARS[1:], z[k + 1:]):
        s[key] = val
    return s


def G(z, o):
    return to_z(step(from_z(z, o), o), o)


# ================================================================ §11.2 fixed point, Jacobian, eigenvalues
def scales(z, o):
    """§11.2: each coordinate's scale is its vector's magnitude or |value|, at least 1e-3."""
    sc = np.maximum(np.abs(z), 1e-3)
    for k in range(len(vec_names(o))):
        m = max(np.hypot(z[2 * k], z[2 * k + 1]), 1e-3)
        sc[2 * k] = sc[2 * k + 1] = m
    return sc


def jacobian(f, z, sc, rel=1e-6):
    Jm = np.zeros((len(z), len(z)))
    for k in range(len(z)):
        h = rel * sc[k]
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        Jm[:, k] = (f(zp) - f(zm)) / (2 * h)
    return Jm


def guess(o):
    """Analytic start: the ideal drive's steady state (psi_r = psi_r* on d, i_T from the load)."""
    i = complex(I_M_REF, (T_LOAD + BF * W_REF) / K_T)
    ws = P * W_REF + (LM / TR) * i.imag / PSI_REF
    r = np.exp(1j * ws * TS)                      # rotation per sample
    u = RS * i + 1j * ws * (SLS * i + (LM / LR) * PSI_REF)
    e = u - RS * i
    y1 = 2 * T1 * e / (r - A_N)
    D = A_N * TS * (e - y1) / (r - A_N)
    we = P * W_REF
    fd = -ws * SLS * i.imag
    fq = ws * SLS * i.real + ws * (LM / LR) * PSI_REF
    s = dict(i=i, psi=PSI_REF + 0j, y1=y1, D=D, cm=PSI_REF + 0j, u_prev=u / r, i_prev=i / r, pending=u,
             w=W_REF, mI=we, we=we, sI=i.imag, dI=u.real - fd, qI=u.imag - fq)
    return to_z(s, o)


def fixed_point(o):
    z = guess(o)
    f = lambda z: G(z, o) - z
    for it in range(60):
        r = f(z)
        if np.max(np.abs(r) / scales(z, o)) < 1e-13:
            break
        z = z - np.linalg.solve(jacobian(f, z, scales(z, o)), r)
    return z, np.max(np.abs(f(z)) / scales(z, o)), it


def analyse(o):
    z, res, it = fixed_point(o)
    sc = scales(z, o)
    Jm = jacobian(lambda z: G(z, o), z, sc)
    ev, V = np.linalg.eig(Jm)
    k = int(np.argmax(np.abs(ev)))
    v = np.abs(V[:, k]) / sc                       # parts relative to each state's scale (§11.2)
    nm = names(o)
    parts = {}
    for n, x in zip(nm, v):
        base = n[:-2] if n.endswith(('.d', '.q')) else n
        parts[base] = np.hypot(parts.get(base, 0.0), x)
    top = max(parts.values())
    parts = sorted(((n, x / top) for n, x in parts.items()), key=lambda p: -p[1])
    return dict(z=z, res=res, it=it, ev=ev, dom=ev[k], parts=parts, s=from_z(z, o))


# ================================================================ the tool's numbers (constants, not read)
TOOL = {  # `mrasweep linearise <base> --set observer.comp_fade_w_rad_s=F --set inverter.delay_samples=D --json`
    # (the mode listing as the tool gave it after 2026-12-24, relative to the fixed point's scales;
    # before, relative to the tripped run's end state, it named mras.w_e_hat first)
    (0, 0): (-1.1658756236228027, 'unstable', 'u_meas_prev 1.00, ctl.t_pi.integral 0.22, mras.w_e_hat 0.09, x.i_s 0.03'),
    (1, 0): (-1.1081362018760197, 'unstable', 'inverter.pending 1.00, u_meas_prev 0.90, ctl.t_pi.integral 0.21, mras.w_e_hat 0.10'),
    (0, -1): (0.9990873443499956, 'stable', 'ctl.t_pi.integral 1.00, ctl.speed_pi.integral 0.42, ctl.m_pi.integral 0.36, x.psi_r 0.20'),
    (1, -1): (0.999087353439783, 'stable', 'ctl.t_pi.integral 1.00, ctl.speed_pi.integral 0.42, ctl.m_pi.integral 0.34, x.psi_r 0.20'),
}
TOOL_KINK_MARGIN = 4.833136405403591e-2   # corner fade, both delays: distance to the fade top, of w_0
# last row of `mrasweep sim <base> --set observer.comp_fade_w_rad_s=-1 --trace-every 1` (t = 4.2999 s),
# written in the frame of that row's psi_i (8 significant digits): delay 0
TOOL_TRACE = {'w_m': 49.999059, 'w_m_hat': 50.000001, '|psi_i|': 0.44999137, '|psi_r|': 0.44994791,
              '|psi_v|': 0.44994732, 'i.d': 1.5151515, 'i.q': 2.0479643, 'u_applied.d': -3.7628880,
              'u_applied.q': 64.547121, 'T_e': 2.5738087}
TOL_EIG = 1e-6


def trace_quantities(res, o):
    s = res['s']
    s2 = step(s, o)
    rot = s2['cm'] / abs(s2['cm'])
    q = {'w_m': s['w'], 'w_m_hat': s2['we'] / P, '|psi_i|': abs(s2['cm']), '|psi_r|': abs(s['psi']),
         '|psi_v|': abs(s2['_psi_v']), 'i.d': (s['i'] / rot).real, 'i.q': (s['i'] / rot).imag,
         'u_applied.d': (s2['_applied'] / rot).real, 'u_applied.q': (s2['_applied'] / rot).imag,
         'T_e': 1.5 * P * (LM / LR) * cross(s['psi'], s['i'])}
    return q, s2['_wf']


BASE = ['--preset', 'paper-working', '--set', 'trid.method=off', '--set', 'sensors.u_offset_alpha_v=0',
        '--set', 'sensors.u_offset_beta_v=0', '--set', 'sim.t_end_s=3.5', '--set', 'metrics.startup_s=0.3',
        '--set', 'metrics.ss_window_s=0.4', '--set', 'scenario.speed_initial_rad_s=100',
        '--set', 'scenario.speed_changes=[{t_s=1.5,to=50,ramp_s=0.5}]',
        '--set', 'scenario.load_changes=[{t_s=0.5,to=2.5238,ramp_s=0.2}]']


def live_tool(binary):
    """With --tool BIN: the tool's verdicts now, from `BIN linearise ... --json` (the constants above are
    what it said when this model was written; the comparison then checks the tool of today)."""
    global TOOL_KINK_MARGIN
    for (d, f) in list(TOOL):
        out = subprocess.run([binary, 'linearise', *BASE, '--set', f'observer.comp_fade_w_rad_s={f}',
                              '--set', f'inverter.delay_samples={d}', '--json'],
                             check=True, capture_output=True, text=True).stdout
        r = json.loads(out)[0]
        lam = max(r['eigenvalues'], key=lambda e: np.hypot(*e))
        TOOL[(d, f)] = (lam[0], r['lin_class'], r['lin_mode_states'])
        if f == 0:
            TOOL_KINK_MARGIN = r['lin_kink_margin']
    print(f'the tool: {binary} (live)')


def main():
    if len(sys.argv) == 3 and sys.argv[1] == '--tool':
        live_tool(sys.argv[2])
    elif len(sys.argv) != 1:
        print('usage: fade_band_delay.py [--tool PATH_TO_MRASWEEP]', file=sys.stderr)
        return 2
    ok = True
    print(f'gains: K_p,mras {KP_M:.4f}  K_i,mras {KI_M:.1f}  w_c {W_C:.3f}  fade-rule w_0 {fade_w0(-1):.0f}  '
          f'K_p,w {KP_W:.5f}  K_i,w {KI_W:.4f}  K_p,i {KP_C:.3f}  K_i,i {KI_C:.1f}')
    print(f'{"case":22s} {"mine":>14s} {"tool":>14s} {"diff":>9s}  verdict   | doc-first-guess model')
    for (d, f), (lt, vt, mt) in TOOL.items():
        o = Opts(d, f)
        r = analyse(o)
        g = analyse(Opts(d, f, doc_first_guess=True))
        lam = r['dom']
        rho = abs(lam)
        verdict = 'stable' if rho < 1 else 'unstable'
        diff = abs(lam - lt)
        good = verdict == vt and diff <= TOL_EIG and abs(lam.imag) < 1e-9
        ok &= good
        name = f'delay {d}, fade {"corner" if f == 0 else "rule"}'
        print(f'{name:22s} {lam.real:14.9f} {lt:14.9f} {diff:9.1e}  {verdict:8s} {"OK" if good else "FAIL"}'
              f'  | {g["dom"].real:.6f} ({(g["dom"].real - lt) / abs(lt):+.2e} rel)')
        print(f'    {len(r["z"])} states, Newton {r["it"]} iterations, residual {r["res"]:.1e}; '
              f'mode (mine): ' + ', '.join(f'{n} {x:.2f}' for n, x in r['parts'][:4]))
        print(f'    mode (tool): {mt}')
        lead_mine, lead_tool = r['parts'][0][0], mt.split(' ')[0]
        good = lead_mine == lead_tool
        ok &= good
        print(f'    the state leading the mode: {lead_mine} (mine), {lead_tool} (tool) {"OK" if good else "FAIL"}')
        q, wf = trace_quantities(r, o)
        print(f'    fixed point: w_m {q["w_m"]:.7f}, w_m_hat {q["w_m_hat"]:.7f}, |psi_r| {q["|psi_r|"]:.7f}, '
              f'|psi_v| {q["|psi_v|"]:.7f}, |psi_hat| {q["|psi_i|"]:.7f}, i_dq ({q["i.d"]:.6f}, {q["i.q"]:.6f}), w_f {wf:.6f}')
        if f == 0:
            margin = (1.5 * fade_w0(0) - abs(wf)) / fade_w0(0)
            good = abs(margin - TOOL_KINK_MARGIN) < 1e-9
            ok &= good
            print(f'    fade-top margin {margin:.12e} vs tool lin_kink_margin {TOOL_KINK_MARGIN:.12e} {"OK" if good else "FAIL"}')
        else:
            worst = max(abs(q[k] - TOOL_TRACE[k]) / max(abs(TOOL_TRACE[k]), 0.45) for k in TOOL_TRACE)
            good = worst < 1e-5
            ok &= good
            print(f'    vs the tool\'s end-of-run trace: worst relative difference {worst:.1e} {"OK" if good else "FAIL"}')
    print('agree' if ok else 'DISAGREE')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
