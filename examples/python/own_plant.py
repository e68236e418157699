#!/usr/bin/env python3
"""Your own plant, shoal's controllers: the paper's fleet, each vehicle simulated in NumPy.

This is the pattern for driving a simulator (or vehicles) that shoal does not own from
Python: one `shoal.Controller` per follower, the virtual leaders from `shoal.Leaders`, and a
loop that, every step,

  1. collects every follower's broadcast estimate (what it sends at the start of the step),
  2. hands each controller its vehicle's measured eta, nu, the estimates and leader states,
  3. applies the returned tau to the plant over dt.

The plant below is the 5-DOF vehicle model of docs/paper.md (diagonal mass and damping,
Coriolis terms, pitch restoring moment) with the paper's disturbance, integrated with explicit
Euler as `shoal run` does. Replace `Vehicle.step` with your own simulator.

With the plant written like shoal's, the run reproduces `shoal run` of the same scenario: the
script compares every follower's eta, nu and tau with `shoal.run` at each recorded step and
exits 1 if they differ by more than --tolerance (default 1e-9):

    python3 examples/python/own_plant.py --horizon 10

Needs the shoal package (pip install ./crates/shoal-py) and numpy.
"""

import argparse
import math
import sys

import numpy as np

import shoal


def sgn(x: np.ndarray) -> np.ndarray:
    """sgn with sgn(0) = 0, as the disturbance model uses it."""
    return np.sign(x)


class PaperDisturbance:
    """The paper's disturbance in the body frame (docs/paper.md):
    tau_d,i = a_i cos(t/60) + b_i sin(t/70) + c_i sgn(nu_i)."""

    cos_amp = np.array([0.6, 0.2, 0.6, 0.5, 0.5])
    sin_amp = np.array([0.7, 0.3, 0.8, 0.5, 0.2])
    sign_amp = np.array([0.5, 0.3, 0.2, 0.6, 0.4])

    def force(self, t: float, nu: np.ndarray) -> np.ndarray:
        time_part = self.cos_amp * math.cos(t / 60.0) + self.sin_amp * math.sin(t / 70.0)
        return time_part + self.sign_amp * sgn(nu)


class Vehicle:
    """A 5-DOF AUV (eta = x, y, z, theta, psi in the earth frame; nu = u, v, w, q, r in the
    body frame): M nu' + C(nu) nu + D nu + g(eta) = tau + tau_d, eta' = J(eta) nu."""

    def __init__(self, params: dict, eta0, nu0, disturbance):
        self.mass = np.asarray(params["mass"], dtype=float)
        self.inverse_mass = 1.0 / self.mass
        self.damping = np.asarray(params["damping"], dtype=float)
        self.k_theta = float(params["k_theta"])
        self.munk_sign = float(params["munk_sign"])
        self.eta = np.array(eta0, dtype=float)
        self.nu = np.array(nu0, dtype=float)
        self.disturbance = disturbance

    def step(self, t: float, dt: float, tau: np.ndarray) -> None:
        """One explicit Euler step from t under tau (held over the step)."""
        theta, psi = self.eta[3], self.eta[4]
        st, ct = math.sin(theta), math.cos(theta)
        if ct < 1e-6:
            raise RuntimeError(f"pitch {theta} rad: the kinematics are singular at ±90°")
        sp, cp = math.sin(psi), math.cos(psi)
        u, v, w, q, r = self.nu
        m, d = self.mass, self.damping
        hydro = np.array([
            -m[1] * v * r + m[2] * w * q + d[0] * u,
            m[0] * u * r + d[1] * v,
            -m[0] * u * q + d[2] * w,
            -self.munk_sign * (m[2] - m[0]) * u * w + d[3] * q + self.k_theta * st,
            -(m[0] - m[1]) * u * v + d[4] * r,
        ])
        force = tau + self.disturbance.force(t, self.nu)
        nu_dot = (force - hydro) * self.inverse_mass
        eta_dot = np.array([
            ct * cp * u - sp * v + st * cp * w,
            ct * sp * u + cp * v + st * sp * w,
            -st * u + ct * w,
            q,
            r * (1.0 / ct),
        ])
        self.eta = self.eta + eta_dot * dt
        self.nu = self.nu + nu_dot * dt


CHANNELS = ["x", "y", "z", "theta", "psi", "u", "v", "w", "q", "r",
            "tau_u", "tau_v", "tau_w", "tau_q", "tau_r"]


def simulate(scenario: shoal.Scenario, horizon: float, record_every: float) -> dict:
    """Steps the fleet for `horizon` seconds; returns per follower an array of recorded rows
    (the CHANNELS at t = 0, record_every, 2 record_every, ... horizon)."""
    dt = scenario.dt
    steps = round(horizon / dt)
    every = round(record_every / dt)
    names = scenario.followers
    controllers = {n: shoal.Controller(scenario, n) for n in names}
    vehicles = {}
    for n in names:
        f = scenario.follower(n)
        vehicles[n] = Vehicle(f["truth"], f["eta0"], f["nu0"], PaperDisturbance())
    leaders = shoal.Leaders(scenario)
    rows = {n: [] for n in names}
    for k in range(steps + 1):
        t = k * dt
        states = leaders.at(t)
        broadcasts = {n: c.estimate for n, c in controllers.items()}
        for n in names:
            vehicle = vehicles[n]
            tau = controllers[n].step(vehicle.eta, vehicle.nu, broadcasts, states, dt)
            if k % every == 0:
                rows[n].append(np.concatenate([vehicle.eta, vehicle.nu, tau]))
            vehicle.step(t, dt, tau)
    return {n: np.array(r) for n, r in rows.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=10.0, help="simulated seconds (10)")
    ap.add_argument("--tolerance", type=float, default=1e-9,
                    help="largest difference from shoal.run allowed (1e-9)")
    args = ap.parse_args()
    scenario = shoal.paper()
    record_every = 0.1
    mine = simulate(scenario, args.horizon, record_every)
    reference = shoal.run(scenario, horizon=args.horizon, record_every=record_every)
    worst, where = 0.0, None
    for n, rows in mine.items():
        if len(rows) != len(reference):
            print(f"{n}: {len(rows)} rows, shoal.run has {len(reference)}", file=sys.stderr)
            return 1
        for j, channel in enumerate(CHANNELS):
            diff = np.abs(rows[:, j] - reference[f"{n}.{channel}"])
            if diff.max() > worst:
                worst, where = float(diff.max()), f"{n}.{channel}"
    compared = sum(r.size for r in mine.values())
    print(f"own plant vs shoal.run over {args.horizon:g} s: {compared} values compared, "
          f"largest difference {worst:.3g} ({where})")
    if compared == 0:
        print("nothing was compared", file=sys.stderr)
        return 1
    if worst > args.tolerance:
        print(f"the difference exceeds the tolerance {args.tolerance:g}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
