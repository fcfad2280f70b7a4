"""The simulator's paper step against an independent, numpy reference (paper-notes §4-§9, §13).

The reference below is written from the equations, not from the package: Pinocchio is called
directly (crba, computeCoriolisMatrix, computeGeneralizedGravity, aba) and everything else is
numpy on whole vectors. Only the discrete timing conventions were taken from the simulator,
because the equations leave them open:

* step k at t_k = k h measures (q_k, q̇_k) and evaluates M, C, G there;
* the observer is first updated at k = 1, over the period [t_{k-1}, t_k], with the torque
  τ_{k-1} applied in it: the backward-difference residual τ_raw = (p_k - p_{k-1})/h - w_{k-1}
  - τ_{k-1} (w = Cᵀq̇ - G), ξ by explicit Euler with the previous e_vir and v_F, then s_o, the
  injection u = -α sign(s_o) - Φ2(s_o), the exact zero-order-hold low-pass ū, v_F += h u, and
  the dual-layer law on α (r_o first, α clamped at 0);
* the admittance model outputs q_r = q_d + z, q̇_r = q̇_d + ż, q̈_r = q̈_d + z̈ with z̈ from the
  current estimate, then advances (z, ż) by explicit Euler;
* the controller (Eq. 15) uses Φe1 with the paper-literal polynomial branch iff |e1,i| ≤ φ;
* the plant is classical RK4 over h with τ_k held and the joint spring evaluated at each stage;
* the record of step k holds (q_k, q̇_k), the true τ_ext there, τ_k and the blocks' states
  after their update at step k.

Why 1e-12 is attainable: both sides perform the same arithmetic on the same inputs, but not
necessarily in the same order (numpy's BLAS matrix-vector products against compiled loops,
x / ‖x‖^ρ against g·x, 1 - exp against -expm1), so they differ by a few ulps per step. The closed
loop is smooth away from the switching surfaces (sign(s_o), sign(δ_o), the φ band, the contact
q_i = q_e,i), and over 500 steps none of those arguments comes within rounding of its switch, so
the ulp-level differences are propagated with bounded gain instead of being amplified into
different branches. Measured: q, q̇, τ, q_r, e1, s_ec agree to 1e-15 relative.

Tolerance: max |ours - reference| ≤ 1e-12 · max(1, max |reference|) per signal. The one place
where an ulp is amplified is the backward difference (p_k - p_{k-1})/h: it turns an ulp of the
momentum p into eps·|p|/h (2e-11 N m for |p| = 10 kg m²/s at h = 1e-4), and s_o, ū, v_F, α_o,
r_o, e_vir inherit that, so they also get 16 · eps · max|p| / h (measured: 0.8 to 2.6 of those
units; BLAS M @ q̇ against the compiled row sums of p already differ by an ulp). A wrong equation
or timing convention gives differences of order h (1e-4 relative) or more, far above either
bound, so a failure here is a real discrepancy, not noise.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.robots import ROBOTS
from arbitrary_time.simulation import build_simulator

H = 1e-4
DURATION = 0.05  # 500 steps

# Paper parameters (paper-notes §11), written out again here on purpose.
OBS = dict(T1=1.0, rho1=1 / 3, T2=1.0, rho2=1 / 3, beta_od=0.1, a_o=0.999, delta_od=0.09,
           gamma_o=470.0, eps_o=0.65, iota=1e-3)
CTRL = dict(T1=1.5, rho1=1 / 3, T2=1.5, rho2=1 / 3, band=1e-3)
ADM = dict(Md=1.0, Cd=20.0, Kd=100.0)
KE = 10.0


# ----------------------------------------------------------------------------------------------
# Reference implementation
# ----------------------------------------------------------------------------------------------
def phi(x: np.ndarray, T: float, rho: float) -> np.ndarray:
    """Φ(x) = exp(‖x‖^ρ) x / (T ρ ‖x‖^ρ), Φ(0) = 0 (paper-notes §1)."""
    n = np.linalg.norm(x)
    if n == 0.0:
        return np.zeros_like(x)
    return np.exp(n ** rho) / (T * rho) * x / n ** rho


def f(e: float, T: float, rho: float) -> float:
    """Scalar f(e) = exp(|e|^ρ) |e|^(1-ρ) sign(e) / (T ρ)."""
    return math.exp(abs(e) ** rho) * abs(e) ** (1 - rho) * np.sign(e) / (T * rho)


def f_prime(e: float, T: float, rho: float) -> float:
    """f'(e) = exp(|e|^ρ) (ρ + (1-ρ)|e|^(-ρ)) / (T ρ)."""
    return math.exp(abs(e) ** rho) * (rho + (1 - rho) * abs(e) ** -rho) / (T * rho)


def phi_e1(e1: np.ndarray, T: float, rho: float, band: float):
    """Φe1 and dΦe1/de1 per joint, paper-literal polynomial branch (paper-notes §9)."""
    zeta = f(band, T, rho)
    k1 = zeta * (2 - rho) / band
    k2 = zeta * (rho - 1) / band ** 2
    val, slope = np.zeros_like(e1), np.zeros_like(e1)
    for i, e in enumerate(e1):
        if abs(e) > band:
            val[i], slope[i] = f(e, T, rho), f_prime(e, T, rho)
        else:
            val[i] = k1 * e + k2 * np.sign(e) * e * e
            slope[i] = k1 + 2 * k2 * abs(e)
    return val, slope


def spring(q: np.ndarray, qe: np.ndarray) -> np.ndarray:
    """τ_ext,i = ke (q_i - qe_i) if q_i ≥ qe_i, else 0 (paper-notes §4)."""
    return np.where(q >= qe, KE * (q - qe), 0.0)


def reference_run(model: pin.Model, q0, qe, qd, n_steps: int) -> dict[str, np.ndarray]:
    """The paper step, n_steps times; returns every recorded signal, one row per step."""
    dyn, plant = model.createData(), model.createData()
    nv = model.nv
    q, dq = np.array(q0, float), np.zeros(nv)
    tau = np.zeros(nv)
    # observer state
    xi = pin.crba(model, dyn, q) @ dq
    p_prev = xi.copy()
    w_prev = pin.computeCoriolisMatrix(model, dyn, q, dq).T @ dq \
        - pin.computeGeneralizedGravity(model, dyn, q)
    v_f, s_o, e_vir, u_bar = (np.zeros(nv) for _ in range(4))
    alpha, r_o = 0.0, 0.0
    filt = 1.0 - math.exp(-H / OBS["iota"])
    # admittance state
    z, dz = np.zeros(nv), np.zeros(nv)
    out = {k: [] for k in ("q", "dq", "tau", "tau_ext", "tau_ext_hat", "s_o", "e_vir",
                           "alpha_o", "r_o", "u_bar", "q_r", "dq_r", "e1", "s_ec", "p")}
    for k in range(n_steps):
        t = k * H
        M = pin.crba(model, dyn, q)
        C = pin.computeCoriolisMatrix(model, dyn, q, dq)
        G = pin.computeGeneralizedGravity(model, dyn, q)
        p = M @ dq
        w = C.T @ dq - G
        if k >= 1:  # observer over the period that ended, with the torque applied in it
            tau_raw = (p - p_prev) / H - w_prev - tau
            xi = xi + H * (w_prev + tau - phi(e_vir, OBS["T1"], OBS["rho1"]) + v_f)
            e_vir = xi - p
            s_o = v_f - tau_raw
            u = -alpha * np.sign(s_o) - phi(s_o, OBS["T2"], OBS["rho2"])
            u_bar = u_bar + filt * (u - u_bar)
            v_f = v_f + H * u
            delta = alpha - np.linalg.norm(u_bar) / OBS["a_o"] - OBS["eps_o"]
            if abs(delta) > OBS["delta_od"]:
                r_o += H * OBS["gamma_o"] * abs(delta)
            beta = OBS["beta_od"] + r_o
            alpha = max(0.0, alpha - H * beta * np.sign(delta))
        p_prev, w_prev = p, w
        tau_hat = v_f
        # admittance (Eq. 2)
        q_d, dq_d, ddq_d = qd(t)
        ddz = (-tau_hat - ADM["Cd"] * dz - ADM["Kd"] * z) / ADM["Md"]
        q_r, dq_r, ddq_r = q_d + z, dq_d + dz, ddq_d + ddz
        z, dz = z + H * dz, dz + H * ddz
        # controller (Eq. 15)
        e1, e2 = q - q_r, dq - dq_r
        pe1, slope = phi_e1(e1, CTRL["T1"], CTRL["rho1"], CTRL["band"])
        s_ec = e2 + pe1
        acc = ddq_r - slope * e2 - phi(s_ec, CTRL["T2"], CTRL["rho2"])
        tau = C @ dq + G - tau_hat + M @ acc
        for name, value in (("q", q), ("dq", dq), ("tau", tau), ("tau_ext", spring(q, qe)),
                            ("tau_ext_hat", v_f), ("s_o", s_o), ("e_vir", e_vir),
                            ("alpha_o", [alpha]), ("r_o", [r_o]), ("u_bar", u_bar),
                            ("q_r", q_r), ("dq_r", dq_r), ("e1", e1), ("s_ec", s_ec), ("p", p)):
            out[name].append(np.array(value, dtype=float))
        # plant: RK4 with tau held, the environment at every stage
        def acc_of(qs, vs):
            return pin.aba(model, plant, qs, vs, tau + spring(qs, qe))
        a1 = acc_of(q, dq)
        v2 = dq + 0.5 * H * a1
        a2 = acc_of(q + 0.5 * H * dq, v2)
        v3 = dq + 0.5 * H * a2
        a3 = acc_of(q + 0.5 * H * v2, v3)
        v4 = dq + H * a3
        a4 = acc_of(q + H * v3, v4)
        q = q + H / 6 * (dq + 2 * v2 + 2 * v3 + v4)
        dq = dq + H / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return {k: np.array(v) for k, v in out.items()}


def sinusoid(center, amplitude, frequency):
    """q_d = c + a sin(2π f t) with analytic derivatives."""
    c, a, w = (np.asarray(x, float) for x in (center, amplitude, 2 * np.pi * np.asarray(frequency)))
    return lambda t: (c + a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t))


# ----------------------------------------------------------------------------------------------
PANDA_HOME = np.array(ROBOTS["panda"].home)
CASES = {
    # the paper's arm, reference and initial posture: contact active on both joints
    "twolink-paper": dict(robot="twolink", reference="paper", q0=(3 * math.pi / 4, math.pi / 4),
                          qe=np.zeros(2), qd=sinusoid([0, 0], [0.5, 0.5], [0.175, 0.1])),
    # starts inside the φ band of Φe1 (polynomial branch) and off contact on joint 2
    "twolink-band": dict(robot="twolink", reference="paper", q0=(5e-4, -3e-4),
                         qe=np.zeros(2), qd=sinusoid([0, 0], [0.5, 0.5], [0.175, 0.1])),
    # Panda (fingers locked), default sinusoid about home, initial offset 0.2 rad per joint
    "panda": dict(robot="panda", reference="sinusoid", q0=tuple(PANDA_HOME + 0.2),
                  qe=PANDA_HOME, qd=sinusoid(PANDA_HOME, [0.2] * 7, [0.2] * 7)),
}

SIGNALS = ("q", "dq", "tau", "tau_ext", "tau_ext_hat", "s_o", "e_vir", "alpha_o", "r_o",
           "u_bar", "q_r", "dq_r", "e1", "s_ec")
# signals computed from the backward-difference residual (see test_signal_matches_reference)
RESIDUAL_SIGNALS = ("s_o", "u_bar", "tau_ext_hat", "alpha_o", "r_o", "e_vir")


@pytest.fixture(scope="module", params=list(CASES))
def runs(request):
    case = CASES[request.param]
    config = SimulationConfig(robot=case["robot"], environment="joint_spring",
                              environment_params={"sign": "paper"},
                              reference=case["reference"], duration=DURATION, record_every=1,
                              q0=case["q0"])
    sim = build_simulator(config)
    result = sim.run()
    ref = reference_run(sim.model.model, case["q0"], case["qe"], case["qd"], sim.n_steps)
    return request.param, result, ref


def test_same_configuration(runs):
    """The case really is the paper's configuration (parameters the reference hard-codes)."""
    _, result, ref = runs
    assert result.status == "completed"
    assert result["q"].shape == ref["q"].shape == (500, ref["q"].shape[1])
    cfg = result.metadata["observer"]["params"]
    assert cfg["rate_source"] == "backward_difference" and not cfg["per_joint_gain"]
    assert result.metadata["controller"]["params"]["variant"] == "paper"


@pytest.mark.parametrize("name", SIGNALS)
def test_signal_matches_reference(runs, name):
    case, result, ref = runs
    ours, theirs = np.asarray(result[name]), ref[name]
    assert ours.shape == theirs.shape, (case, name)
    scale = max(1.0, float(np.abs(theirs).max()))
    tol = 1e-12 * scale
    if name in RESIDUAL_SIGNALS:
        # (p_k - p_{k-1})/h turns an ulp of p into eps |p| / h (2e-11 N m for |p| = 10 at
        # h = 1e-4); measured differences are 0.8-2.6 such units, 16 are allowed.
        tol += 16 * np.finfo(float).eps * float(np.abs(ref["p"]).max()) / H
    diff = float(np.abs(ours - theirs).max())
    assert diff <= tol, f"{case}: {name} differs by {diff:.3e} (allowed {tol:.3e})"


def test_the_cases_cover_the_branches(runs):
    """The runs go through the regimes the comparison is meant to cover."""
    case, result, ref = runs
    assert np.all(ref["alpha_o"][1:] > 0)  # the adaptation is running
    if case == "twolink-band":
        assert np.any(np.abs(ref["e1"]) <= CTRL["band"])  # polynomial branch of Φe1
        assert np.any(ref["tau_ext"] == 0.0) and np.any(ref["tau_ext"] > 0.0)
    else:
        assert np.all(np.abs(ref["e1"]) > CTRL["band"])
