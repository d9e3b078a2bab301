#!/usr/bin/env python3
"""A force allocator in Python that takes the Rust `force-allocator`'s place in a pipeline.

It reads `grasp/plan` (the contacts, the friction coefficient), `plant/state` (the object's
orientation, for gravity in the object frame) and `control/command` (which contacts bear
load), and publishes `force/setpoint` at `rate_hz`: the smallest contact forces that balance
the object's weight plus `external_wrench` inside the linearised friction cones (the
problem of the Rust allocator, thesis ch. 2):

    min |f|^2  s.t.  G f = -w_ext,  A_c f <= 0 (each contact's `faces`-sided pyramid),
                     f_n,i >= min_normal_force_n (each contact's normal force)

solved in the null space of the grasp map: `f = f_p + N h` with `f_p = -G^+ w_ext`, so
`min |h|^2 s.t. A_c N h + A_c f_p <= 0`. With scipy installed (`solver = "scipy"`, or
`"auto"`) the reduced problem goes to SLSQP; without, to an accelerated dual projected
gradient in numpy (`"numpy"`; at most 20 000 iterations, past which it publishes infeasible,
as the Rust node does the dual gradient's iteration limit). Either way the answer is checked
against the cones before it is published as optimal. As in the Rust node, where no forces of at
least `min_normal_force_n` balance the wrench (a grasp that cannot squeeze), the problem without
that bound is solved instead.

In a pipeline file (the supervisor starts it like any process: `--settings`, `--check`, the
heartbeat on `health/force-allocator`):

    [processes.force-allocator]
    binary = "python3"
    args = ["tools/python/examples/force_allocator.py"]
    depends_on = ["rerun-tap"]
    stop_after = ["grasp-planner"]

    [processes.force-allocator.settings]
    faces = 8
    rate_hz = 200.0
"""

import math
import sys
import time

import numpy as np

import dexpipe
from dexpipe import messages as m
from dexpipe.node import Heartbeat, InvalidSetting, main

try:
    import scipy.optimize
except ImportError:  # scipy is optional
    scipy = None

DEFAULTS = {"faces": 8, "external_wrench": [0.0] * 6, "rate_hz": 200.0, "solver": "auto",
            "min_normal_force_n": 0.5}
# Constraint slack accepted in the answer, N (the solvers' tolerance).
CONE_TOLERANCE_N = 1e-6
# Most iterations of the numpy solver per solve.
MAX_ITERATIONS = 20_000


def validate(settings, world, _hand):
    unknown = set(settings) - set(DEFAULTS)
    if unknown:
        raise InvalidSetting(sorted(unknown)[0], "unknown key")
    s = dict(DEFAULTS, **settings)
    if not (isinstance(s["faces"], int) and 3 <= s["faces"] <= 1024):
        raise InvalidSetting("faces", f"{s['faces']} must be between 3 and 1024")
    wrench = s["external_wrench"]
    if len(wrench) != 6 or not all(math.isfinite(v) for v in wrench):
        raise InvalidSetting("external_wrench", f"{wrench} must be 6 finite numbers")
    if not (math.isfinite(s["rate_hz"]) and 0.0 < s["rate_hz"] <= 2000.0):
        raise InvalidSetting("rate_hz", f"{s['rate_hz']} must be in (0, 2000]")
    least = s["min_normal_force_n"]
    if not (isinstance(least, (int, float)) and math.isfinite(least) and 0.0 <= least <= 1000.0):
        raise InvalidSetting("min_normal_force_n", f"{least} must be in [0, 1000] N")
    if s["solver"] not in ("auto", "scipy", "numpy"):
        raise InvalidSetting("solver", f"{s['solver']!r}: expected auto, scipy or numpy")
    if s["solver"] == "scipy" and scipy is None:
        raise InvalidSetting("solver", "scipy is not installed")
    s["mass_kg"] = float(world.get("object", {}).get("mass_kg", 0.1))
    s["gravity_m_per_s2"] = np.array(world.get("gravity_m_per_s2", [0.0, -9.81, 0.0]))
    return s


def friction_cone_rows(mu, faces):
    """The rows of A_i^c applied to [alpha_n, alpha_t1, alpha_t2] (<= 0), as the Rust
    `force_allocator::friction_cone_rows` builds them."""
    k = np.arange(1, faces + 1)
    phi_k = 2.0 * np.pi * k / faces
    phi_n = 2.0 * np.pi * (k % faces + 1) / faces
    return np.stack([-mu * (np.sin(phi_n) * np.cos(phi_k) - np.sin(phi_k) * np.cos(phi_n)),
                     np.sin(phi_k) - np.sin(phi_n),
                     np.cos(phi_n) - np.cos(phi_k)], axis=1)


def contact_frame(normal):
    """[n, t1, t2] as columns: t1 = normalise(z x n) (x x n when n is along z), t2 = n x t1."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    axis = np.array([1.0, 0.0, 0.0]) if n[0] ** 2 + n[1] ** 2 < 1e-12 else np.array(
        [0.0, 0.0, 1.0])
    t1 = np.cross(axis, n)
    t1 /= np.linalg.norm(t1)
    return np.stack([n, t1, np.cross(n, t1)], axis=1)


def grasp_map(positions, normals):
    """G (6 x 3k): contact-frame forces to the object wrench [force; torque about the
    origin]."""
    blocks = []
    for c, normal in zip(positions, normals):
        r = contact_frame(normal)
        skew = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
        blocks.append(np.vstack([r, skew @ r]))
    return np.hstack(blocks)


class Allocator:
    """The allocation for one set of contacts (grasp map, null space and cone rows computed
    once), warm-started from its previous answer as the wrench changes."""

    def __init__(self, positions, normals, mu, faces, solver, min_normal_n=0.0):
        self.solver = solver
        self.g = grasp_map(positions, normals)
        self.g_pinv = np.linalg.pinv(self.g, rcond=1e-9)
        # An orthonormal basis of the null space of G.
        _, sigma, vt = np.linalg.svd(self.g)
        rank = int(np.sum(sigma > 1e-9 * sigma[0]))
        self.null = vt[rank:].T
        self.cone = np.kron(np.eye(len(positions)), friction_cone_rows(mu, faces))
        # The least normal force: -f_n,i + min <= 0, after the cone rows.
        self.offset = np.zeros(self.cone.shape[0])
        if min_normal_n > 0.0:
            least = -np.kron(np.eye(len(positions)), np.array([[1.0, 0.0, 0.0]]))
            self.cone = np.vstack([self.cone, least])
            self.offset = np.concatenate([self.offset, np.full(len(positions), min_normal_n)])
        self.a = self.cone @ self.null
        self.step = 2.0 / max(np.linalg.norm(self.a @ self.a.T, 2), 1e-12)
        self.h = np.zeros(self.null.shape[1])
        self.lam = np.zeros(self.a.shape[0])

    def _reduced(self, b):
        """min |h|^2 s.t. a h + b <= 0: (h, iterations)."""
        a = self.a
        if self.solver == "scipy":
            result = scipy.optimize.minimize(
                lambda h: h @ h, self.h, jac=lambda h: 2.0 * h, method="SLSQP",
                constraints=[{"type": "ineq", "fun": lambda h: -(a @ h + b),
                              "jac": lambda h: -a}],
                options={"ftol": 1e-12, "maxiter": 200})
            return result.x, int(result.nit)
        # The dual: max over lambda >= 0 of -|a' lambda|^2 / 4 - b' lambda, with
        # h = -a' lambda / 2 (stationarity), by accelerated projected gradient ascent (FISTA,
        # restarted when it stops ascending) from the previous multipliers. It stops at the
        # KKT point: h feasible and complementary to lambda.
        lam, y, t = self.lam, self.lam.copy(), 1.0
        for iteration in range(1, MAX_ITERATIONS + 1):
            gradient = a @ (-0.5 * (a.T @ y)) + b
            lam_next = np.maximum(0.0, y + self.step * gradient)
            h = -0.5 * (a.T @ lam_next)
            slack = a @ h + b
            if np.max(slack) <= CONE_TOLERANCE_N * 1e-3 and \
                    abs(lam_next @ slack) <= CONE_TOLERANCE_N * 1e-6:
                break
            t_next = 0.5 * (1.0 + math.sqrt(1.0 + 4.0 * t * t))
            if (lam_next - lam) @ gradient < 0.0:
                t_next, y = 1.0, lam_next
            else:
                y = lam_next + ((t - 1.0) / t_next) * (lam_next - lam)
            lam, t = lam_next, t_next
        else:
            # Not converged (an ill-conditioned grasp; scipy's SLSQP copes): no answer.
            self.lam = np.zeros_like(self.lam)
            return None, iteration
        self.lam = lam_next
        return h, iteration

    def solve(self, wrench):
        """(status, forces 3 per contact or None, iterations) balancing `wrench`."""
        f_p = -self.g_pinv @ wrench
        if np.linalg.norm(self.g @ f_p + wrench) > 1e-9 * max(1.0, np.linalg.norm(wrench)):
            return m.AllocationStatus.RANK_DEFICIENT, None, 0
        iterations = 0
        if self.null.shape[1] > 0:
            h, iterations = self._reduced(self.cone @ f_p + self.offset)
            if h is None:
                # Published as infeasible, as the Rust node does an iteration limit.
                return m.AllocationStatus.INFEASIBLE, None, iterations
            self.h = h
        forces = f_p + self.null @ self.h
        if np.max(self.cone @ forces + self.offset) > CONE_TOLERANCE_N:
            return m.AllocationStatus.INFEASIBLE, None, iterations
        return m.AllocationStatus.OPTIMAL, forces.reshape(-1, 3), iterations


def allocate(positions, normals, mu, faces, wrench, solver, min_normal_n=0.0):
    """One allocation from scratch: (status, forces or None, iterations)."""
    return Allocator(positions, normals, mu, faces, solver, min_normal_n).solve(
        np.asarray(wrench, float))


def run(transport, s, _world, _hand):
    solver = s["solver"] if s["solver"] != "auto" else ("scipy" if scipy else "numpy")
    plans = transport.subscribe("grasp/plan")
    states = transport.subscribe("plant/state")
    commands = transport.subscribe("control/command")
    setpoints = transport.publish("force/setpoint")
    heartbeat = Heartbeat(transport)
    # Woken by plans and the period; the commands (1 kHz) and states are read at each tick.
    waiter = transport.waiter()
    waiter.attach(plans)
    period_ns = int(1e9 / s["rate_hz"])
    plan = None
    rotation = np.eye(3)
    state_stamp = None
    bears_load = [True] * m.MAX_CONTACTS
    outcome = "waiting for a grasp plan"
    allocator, without_least, solved_for = None, None, None
    heartbeat.beat(m.ProcessState.STARTING, f"python allocator ({solver})")
    print(f"python force allocator ({solver} solver) at {s['rate_hz']} Hz", file=sys.stderr,
          flush=True)
    next_tick = dexpipe.monotonic_now_ns()
    while True:
        timeout_s = max(0.0, (next_tick - dexpipe.monotonic_now_ns()) / 1e9)
        if waiter.wait(min(timeout_s, 0.1)) is None:
            break
        changed = False
        if (new := plans.latest_copy()) is not None:
            changed = plan is None or bytes(new.contacts) != bytes(plan.contacts) \
                or new.mu != plan.mu or new.num_contacts != plan.num_contacts
            plan = new
        if (c := commands.latest_copy()) is not None:
            mask = [True] * m.MAX_CONTACTS
            for i in range(min(c.num_fingers, m.MAX_FINGERS)):
                mask[i] = c.fingers[i].bears_load == 1
            changed |= mask != bears_load
            bears_load = mask
        tick = dexpipe.monotonic_now_ns() >= next_tick
        if tick:
            next_tick += period_ns
        if not (tick or changed):
            heartbeat.beat_if_due(lambda: (m.ProcessState.RUNNING, outcome))
            continue
        if (st := states.latest_copy()) is not None:
            t = np.array(st.world_from_object)[:3, :3]
            if np.allclose(t.T @ t, np.eye(3), atol=1e-6) and np.linalg.det(t) > 0:
                rotation, state_stamp = t, st.header.stamp_ns
        wrench = np.array(s["external_wrench"], dtype=float)
        wrench[:3] += s["mass_kg"] * (rotation.T @ s["gravity_m_per_s2"])
        n = 0 if plan is None else min(plan.num_contacts, m.MAX_CONTACTS)
        active = [i for i in range(n) if bears_load[i]]
        started = time.perf_counter_ns()
        status, forces, iterations = m.AllocationStatus.NO_CONTACTS, None, 0
        if active and plan.mu > 0:
            key = (bytes(plan.contacts), plan.mu, tuple(active))
            if key != solved_for:
                contacts = ([plan.contacts[i].position_m for i in active],
                            [plan.contacts[i].normal for i in active], plan.mu, s["faces"],
                            solver)
                allocator = Allocator(*contacts, s["min_normal_force_n"])
                without_least = Allocator(*contacts)
                solved_for = key
            status, forces, iterations = allocator.solve(wrench)
            if status == m.AllocationStatus.INFEASIBLE and s["min_normal_force_n"] > 0.0:
                status, forces, iterations = without_least.solve(wrench)
        solve_ns = time.perf_counter_ns() - started
        new_outcome = f"{status.name.lower().replace('_', ' ')}, {len(active)} contacts " \
            f"({solver})"
        if new_outcome != outcome:
            # Logged on a change only, as the Rust allocator logs its outcomes.
            print(f"plan {plan.header.seq if plan else 0}: {new_outcome}", file=sys.stderr,
                  flush=True)
            outcome = new_outcome

        def fill(sp):
            sp.plan_seq = 0 if plan is None else plan.header.seq
            sp.status = status
            sp.num_contacts = n
            for j, w in enumerate(wrench):
                sp.wrench[j] = w
            if forces is not None:
                for i, f in zip(active, forces):
                    sp.forces_n[i][0], sp.forces_n[i][1], sp.forces_n[i][2] = f
                sp.norm_n = float(np.linalg.norm(forces))
            sp.iterations = min(iterations, 2**32 - 1)
            sp.solve_ns = solve_ns
        setpoints.publish(fill, origin_stamp_ns=state_stamp)
        heartbeat.msgs_out = setpoints.seq
        heartbeat.msgs_in = plans.accepted_count + states.accepted_count + \
            commands.accepted_count
        heartbeat.invalid_in = plans.invalid_count + states.invalid_count + \
            commands.invalid_count
        heartbeat.last_cycle_ns = solve_ns
        state = m.ProcessState.RUNNING if status == m.AllocationStatus.OPTIMAL \
            else m.ProcessState.DEGRADED
        heartbeat.beat_if_due(lambda: (state, outcome))
    heartbeat.beat(m.ProcessState.STOPPING, "stopping on a signal")
    print(f"stopping on a signal after {setpoints.seq} setpoints", file=sys.stderr, flush=True)
    waiter.close()


if __name__ == "__main__":
    main("force-allocator", "dexpipe force allocator in Python", validate, run)
