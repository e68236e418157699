#!/usr/bin/env python3
"""A vehicle plant in plain Python (NumPy), driven by shoal's controller over Zenoh.

This is the starting point for connecting your own simulator (or vehicle) to shoal: the
controller runs in `shoal agent FILE --vehicle F3 --plant external`; this process is the
vehicle. It publishes the vehicle's measured state on `shoal/<fleet>/measurement/<vehicle>`
and applies the force and moment tau the agent publishes on `shoal/<fleet>/command/<vehicle>`
(docs/network.md, "External plants", has the message layout).

Run it under `shoal fleet`, which writes the network plan and starts the agents and leaders:

    shoal fleet examples/python/one_vehicle.toml --plants external \
        --plant-command "python3 examples/python/external_plant.py" --dt 0.01 --horizon 30

`shoal fleet` starts the command once per follower with the environment variables
SHOAL_VEHICLE (the follower), SHOAL_NET (the network plan) and SHOAL_SCENARIO (the scenario).
Or by hand, beside `shoal leaders` and `shoal agent ... --plant external`:

    python3 external_plant.py --vehicle F3 --net net.toml --scenario one_vehicle.toml

Needs Python 3.11 (tomllib), numpy and eclipse-zenoh from PyPI.
"""

import argparse
import json
import os
import struct
import sys
import time
import tomllib

import numpy as np
import zenoh

SCHEMA_VERSION = 3
MEASUREMENT, COMMAND = 4, 5  # the payload enum's variant indices


# --- the wire format: postcard (LEB128 varints, little-endian f64) -------------------------

def varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def read_varint(buf: bytes, i: int) -> tuple[int, int]:
    n, shift = 0, 0
    while True:
        b = buf[i]
        i += 1
        n |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return n, i


def f64s(values) -> bytes:
    return b"".join(struct.pack("<d", float(x)) for x in values)


def envelope(sender: str, incarnation: int, seq: int, payload: bytes) -> bytes:
    name = sender.encode()
    return (varint(SCHEMA_VERSION) + varint(len(name)) + name + varint(incarnation)
            + struct.pack("<d", time.time()) + varint(seq) + payload)


def measurement(step: int, t: float, eta, nu, q_true=None) -> bytes:
    q = b"\x00" if q_true is None else b"\x01" + f64s(q_true)
    return varint(MEASUREMENT) + varint(step) + struct.pack("<d", t) + f64s(eta) + f64s(nu) + q


def parse_command(buf: bytes, vehicle: str):
    """(step, t, tau) of a command from `vehicle`, or None for anything else."""
    try:
        version, i = read_varint(buf, 0)
        if version != SCHEMA_VERSION:
            return None
        n, i = read_varint(buf, i)
        sender = buf[i:i + n].decode()
        i += n
        _incarnation, i = read_varint(buf, i)
        i += 8  # sent_unix
        _seq, i = read_varint(buf, i)
        variant, i = read_varint(buf, i)
        if sender != vehicle or variant != COMMAND:
            return None
        step, i = read_varint(buf, i)
        (t,) = struct.unpack_from("<d", buf, i)
        tau = np.array(struct.unpack_from("<5d", buf, i + 8))
        return step, t, tau if np.all(np.isfinite(tau)) else None
    except (IndexError, struct.error, UnicodeDecodeError):
        return None


# --- the vehicle: 5-DOF, diagonal mass, Coriolis, damping, pitch restoring ------------------

class Vehicle:
    """The paper's AUV model (mass and damping of shoal's `paper_fit` preset), with an ocean
    current of its own: not the controller's nominal model, which the observer makes up for."""

    mass = np.array([120.0, 300.0, 300.0, 80.0, 80.0])
    damping = np.array([70.0, 100.0, 100.0, 50.0, 50.0])
    k_theta = 69.42

    def __init__(self, eta0, nu0):
        self.eta = np.array(eta0, dtype=float)
        self.nu = np.array(nu0, dtype=float)

    def current(self, t: float) -> np.ndarray:
        return np.array([8.0 * np.cos(0.2 * t), 5.0 * np.sin(0.1 * t), 3.0 * np.cos(0.3 * t),
                         0.0, 2.0 * np.sin(0.15 * t)])

    def step(self, t: float, dt: float, tau: np.ndarray) -> None:
        x, y, z, theta, psi = self.eta
        u, v, w, q, r = self.nu
        m, d = self.mass, self.damping
        hydro = np.array([
            -m[1] * v * r + m[2] * w * q + d[0] * u,
            m[0] * u * r + d[1] * v,
            -m[0] * u * q + d[2] * w,
            -(m[2] - m[0]) * u * w + d[3] * q + self.k_theta * np.sin(theta),
            -(m[0] - m[1]) * u * v + d[4] * r,
        ])
        nu_dot = (tau + self.current(t) - hydro) / m
        ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        eta_dot = np.array([
            ct * cp * u - sp * v + st * cp * w,
            ct * sp * u + cp * v + st * sp * w,
            -st * u + ct * w,
            q,
            r / ct,
        ])
        self.eta = self.eta + eta_dot * dt
        self.nu = self.nu + nu_dot * dt


# --- the process --------------------------------------------------------------------------

def zenoh_config(plan: dict, me: str) -> zenoh.Config:
    p = plan["participants"][me]
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(p.get("role", "peer")))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(plan.get("multicast_scouting", False)))
    if p.get("listen"):
        conf.insert_json5("listen/endpoints", json.dumps(p["listen"]))
    if p.get("connect"):
        conf.insert_json5("connect/endpoints", json.dumps(p["connect"]))
    conf.insert_json5("connect/timeout_ms", "10000")
    if p.get("password"):
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(me))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(p["password"]))
    if plan.get("dictionary_file"):
        conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(plan["dictionary_file"]))
    return conf


def start_barrier(session, fleet: str, me: str, everyone: set, timeout: float = 60.0):
    """Declares this process ready and waits for every other participant (as shoal's do)."""
    token = session.liveliness().declare_token(f"shoal/{fleet}/ready/{me}")
    deadline = time.time() + timeout
    while time.time() < deadline:
        ready = set()
        for reply in session.liveliness().get(f"shoal/{fleet}/ready/*", timeout=0.5):
            if reply.ok is not None:
                ready.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        if everyone <= ready:
            return token
        time.sleep(0.05)
    sys.exit(f"{me}: not everyone became ready: missing {sorted(everyone - ready)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default=os.environ.get("SHOAL_VEHICLE"))
    ap.add_argument("--net", default=os.environ.get("SHOAL_NET"))
    ap.add_argument("--scenario", default=os.environ.get("SHOAL_SCENARIO"))
    args = ap.parse_args()
    if not (args.vehicle and args.net and args.scenario):
        ap.error("--vehicle, --net and --scenario (or SHOAL_VEHICLE, SHOAL_NET, SHOAL_SCENARIO)")
    with open(args.net, "rb") as f:
        plan = tomllib.load(f)
    with open(args.scenario, "rb") as f:
        scenario = tomllib.load(f)
    sim = scenario["simulation"]
    dt, horizon = sim["dt"], sim["horizon"]
    steps = round(horizon / dt)
    spec = next(f for f in scenario["followers"] if f["name"] == args.vehicle)
    vehicle = Vehicle(spec["eta0"], spec.get("nu0", [0.0] * 5))

    fleet, me = plan["fleet"], f"{args.vehicle}-plant"
    session = zenoh.open(zenoh_config(plan, me))
    commands = session.declare_subscriber(f"shoal/{fleet}/command/{args.vehicle}")
    publisher = session.declare_publisher(
        f"shoal/{fleet}/measurement/{args.vehicle}",
        congestion_control=zenoh.CongestionControl.BLOCK, express=True)
    everyone = {name for name, p in plan["participants"].items() if p.get("role") != "router"}
    _token = start_barrier(session, fleet, me, everyone)

    incarnation = int.from_bytes(os.urandom(7), "little")
    seq = 0

    def publish(step: int, q_true=None):
        nonlocal seq
        seq += 1
        payload = measurement(step, step * dt, vehicle.eta, vehicle.nu, q_true)
        publisher.put(envelope(args.vehicle, incarnation, seq, payload))

    clock = plan["clock"]
    newest = None  # (step, t, tau)
    if clock["mode"] == "lock_step":
        timeout = clock["timeout"]
        publish(0)
        for n in range(steps + 1):
            waited = time.time()
            while newest is None or newest[0] < n:
                sample = commands.try_recv()
                if sample is None:
                    if time.time() - waited > timeout:
                        sys.exit(f"{me}: no command for step {n} within {timeout} s")
                    time.sleep(0.0001)
                    continue
                cmd = parse_command(sample.payload.to_bytes(), args.vehicle)
                if cmd is not None and cmd[2] is not None:
                    newest = cmd
            vehicle.step(n * dt, dt, newest[2])
            publish(n + 1)
    else:  # real time: tick on the common clock, apply the newest fresh command
        start, max_age = clock["start_unix"], clock["max_age"]
        for n in range(steps + 1):
            t = n * dt
            time.sleep(max(0.0, start + t - time.time()))
            publish(n)
            while (sample := commands.try_recv()) is not None:
                cmd = parse_command(sample.payload.to_bytes(), args.vehicle)
                if cmd is not None and cmd[2] is not None:
                    newest = cmd
            fresh = newest is not None and t - newest[1] <= max_age
            vehicle.step(t, dt, newest[2] if fresh else np.zeros(5))
    print(f"{me}: {steps + 1} steps; final eta {np.round(vehicle.eta, 3).tolist()}", file=sys.stderr)
    session.close()


if __name__ == "__main__":
    main()
