# dragbench YADE driver (package data; copied into each work directory and run by YADE, not by dragbench).
#
#   yade[-longdouble|-float128|-mpfr150] -n -x [-j N] driver.py params.json
#
# Runs in YADE's own Python (Debian /usr/bin/python3, which has numpy); it must not import dragbench.
# It reads params.json (written by adapters/yade/params.py) and particles.npz (the scene's exact table),
# builds the scene, runs exactly n_steps integrator steps and writes
#   timeseries.csv  one row per sample (step, kinetic_energy, coordination, per-body columns), flushed as it goes
#   contacts.json   the contact constants YADE realized, one entry per material pair seen in contact
#   snapshots.npz   times/positions/velocities every snapshot_every steps (if asked) and the final state
#   DONE            "DONE <n_steps>", written last; its absence means the run did not finish
#   (yade.log)      "dragbench-driver: step <s> of <n> (t = <s dt> s)" every progress_every steps, which
#                   dragbench reads while the run goes to show its progress (adapters/yade/parse.py latest_step)
#   DIVERGED        "<step> <reason>" when the divergence guard stopped the run (exit status 4): every
#                   params["divergence"]["every"] steps, the kinetic energy of all bodies non-finite or above
#                   the limit, or a sphere-sphere overlap ratio u_N/(2R*) above overlap_fraction
# When params["history"] names one, it also reads history.npz (a reference-engine state's springs and forces,
# adapters/yade/params.py history_arrays, SHA-256 checked) and starts from it (pre_step, preset_history).
#
# Time convention.  YADE integrates with leap-frog: within step k the InteractionLoop computes F(x_k)
# from positions x_k and velocities v_{k-1/2}, then NewtonIntegrator sets v_{k+1/2} and x_{k+1}.  The
# sampler runs between the two, so a sample at step s sees x_s and F(x_s); it reports velocities
# synchronised to t = s dt as v_s = v_{s-1/2} + dt/2 a_s (exact for velocity Verlet).  To start from the
# scene's v(0) rather than v(-dt/2), a force-only pre-step computes a_0 and sets v_{-1/2} = v_0 - dt/2 a_0;
# contacts present at t = 0 get their shear history preset so that their first increment is taken with
# v_0, as in the reference engine (see pre_step).  After n_steps steps one force-only step
# evaluates F(x_n) for the last sample.  O.iter therefore runs one ahead of the scene's step count.
# Reported positions are unwrapped (continuous across periodic boundaries), as YADE keeps them and as the
# other engines report them.
import os
import sys

# The work directory (YADE's working directory) must not be on sys.path: a module left there would be
# imported instead of the standard one.  Drop empty and relative entries (resolved against the working
# directory) and entries inside it, before any other import (dragbench also leaves them out of PYTHONPATH:
# adapters/yade/__init__.py driver_environment).
_HERE = os.path.realpath(os.getcwd())
sys.path[:] = [p for p in sys.path if p and os.path.isabs(p) and os.path.realpath(p) != _HERE
               and not os.path.realpath(p).startswith(_HERE + os.sep)]

import json  # noqa: E402
import math  # noqa: E402
import traceback  # noqa: E402


def log(msg):
    print("dragbench-driver: " + msg)
    sys.stdout.flush()


# Collision masks: bodies interact when their masks share a bit, except two bodies with the same mask that
# has a bit of avoidSelfInteractionMask.  So free–free and free–fixed pairs interact, fixed–fixed pairs
# (frozen, kinematic, walls) never do: they exert no force on each other, as in the reference engine.
FREE_MASK, FIXED_MASK, AVOID_MASK = 0b01, 0b11, 0b10


def build(params, arrays):
    from yade import O, utils
    from yade.wrapper import (FrictMat, ForceResetter, InsertionSortCollider, Bo1_Sphere_Aabb, Bo1_Wall_Aabb,
                              InteractionLoop, Ig2_Sphere_Sphere_ScGeom, Ig2_Wall_Sphere_ScGeom,
                              Ip2_FrictMat_FrictMat_MindlinPhys, Law2_ScGeom_MindlinPhys_Mindlin, MatchMaker,
                              NewtonIntegrator, PyRunner)
    from yade.minieigenHP import Vector3

    if params["cell"] is not None:
        O.periodic = True
        O.cell.setBox(*params["cell"])
    for m in params["materials"]:
        O.materials.append(FrictMat(young=m["young"], poisson=m["poisson"], density=m["density"],
                                    frictionAngle=m["friction_angle_rad"], label=m["label"]))
    pos, radii, mat, role = arrays["positions"], arrays["radii"], arrays["material"], arrays["role"]
    vel, angvel = arrays["velocities"], arrays["angular_velocities"]
    for i in range(len(radii)):
        b = utils.sphere(Vector3(*[float(c) for c in pos[i]]), float(radii[i]), material=int(mat[i]))
        bid = O.bodies.append(b)
        if bid != i:
            raise RuntimeError("body id %d != particle index %d" % (bid, i))
        O.bodies[bid].groupMask = FREE_MASK if int(role[i]) == 0 else FIXED_MASK
        st = O.bodies[bid].state
        if int(role[i]) == 1:        # frozen
            st.blockedDOFs = "xyzXYZ"
            st.vel = Vector3(0, 0, 0)
            st.angVel = Vector3(0, 0, 0)
        else:                         # free, or kinematic (blocked; NewtonIntegrator moves it at its velocity)
            if int(role[i]) == 2:
                st.blockedDOFs = "xyzXYZ"
            st.vel = Vector3(*[float(c) for c in vel[i]])
            st.angVel = Vector3(*[float(c) for c in angvel[i]])
    for w in params["walls"]:
        wid = O.bodies.append(utils.wall(w["position"], axis=w["axis"], sense=w["sense"], material=w["material"]))
        O.bodies[wid].groupMask = FIXED_MASK

    pairs = params["pairs"]
    betan = MatchMaker(matches=[(p["a"], p["b"], p["betan"]) for p in pairs])
    betas = MatchMaker(matches=[(p["a"], p["b"], p["betas"]) for p in pairs])
    frict = MatchMaker(matches=[(p["a"], p["b"], p["friction_angle_rad"]) for p in pairs])
    ip2 = Ip2_FrictMat_FrictMat_MindlinPhys(betan=betan, betas=betas, frictAngle=frict)
    bo1 = [Bo1_Sphere_Aabb()] + ([Bo1_Wall_Aabb()] if params["walls"] else [])
    O.engines = [
        ForceResetter(),
        InsertionSortCollider(bo1, verletDist=params["verlet_dist"], avoidSelfInteractionMask=AVOID_MASK),
        InteractionLoop([Ig2_Sphere_Sphere_ScGeom(avoidGranularRatcheting=False), Ig2_Wall_Sphere_ScGeom(
                            hertzian=params["wall_hertzian"])],   # noRatch stays True (measured closer, see mapping)
                        [ip2], [Law2_ScGeom_MindlinPhys_Mindlin()]),
        PyRunner(iterPeriod=runner_period(params), command="_dragbench_sample()", label="sampler"),
        PyRunner(iterPeriod=int(params["divergence"]["every"]), command="_dragbench_guard()", label="guard"),
        PyRunner(iterPeriod=max(1, int(params.get("progress_every", 0))), command="_dragbench_progress()",
                 label="progress", dead=not params.get("progress_every")),
        NewtonIntegrator(damping=0.0, gravity=Vector3(*params["gravity"]), label="newton"),
    ]
    O.dt = params["dt"]
    return O


def runner_period(params):
    """Steps between sampler calls: the sample period, or its gcd with the snapshot period."""
    m, k = int(params["sample_every"]), int(params["snapshot_every"])
    return math.gcd(m, k) if k else m


def wrapper(params):
    """x -> the reported position: YADE's own unwrapped centre, as plain floats (all engines report
    unwrapped positions; see adapters/result.py)."""
    def wrap(pos):
        return [float(pos[0]), float(pos[1]), float(pos[2])]
    return wrap


class Sampler:
    """Records one CSV row per call; called by the PyRunner between InteractionLoop and NewtonIntegrator."""

    def __init__(self, O, params, roles, out):
        from yade.minieigenHP import Vector3
        self.O, self.params, self.out = O, params, out
        self.roles = [int(r) for r in roles]
        self.free = [i for i, r in enumerate(self.roles) if r == 0]
        self.n = len(self.roles)
        rec = params["recording"]
        self.bodies, self.states = rec["bodies"], rec["body_states"]
        self.ke, self.coord = rec["kinetic_energy"], rec["coordination"]
        self.g = Vector3(*params["gravity"])
        self.offset = None       # O.iter of scene step 0, set after the pre-steps
        self.final_step = None   # set for the extra step after the run
        self.final = None
        self.rows = 0
        self.every, self.snap_every = int(params["sample_every"]), int(params["snapshot_every"])
        self.wrap = wrapper(params)
        self.snapshots = {"times": [], "positions": [], "velocities": []}
        self.contacts = {}
        cols = ["step"]
        if self.ke:
            cols.append("kinetic_energy")
        if self.coord:
            cols.append("coordination")
        for b in self.bodies:
            cols += ["fx_%d" % b, "fy_%d" % b, "fz_%d" % b, "contacts_%d" % b]
            if self.states:
                cols += ["%s_%d" % (q, b) for q in ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")]
        out.write(",".join(cols) + "\n")
        out.flush()

    def synced(self, i):
        """(v_s, ω_s) of body i at the sample time: half a kick past the leap-frog v_{s-1/2}."""
        O, st = self.O, self.O.bodies[i].state
        if self.roles[i] != 0:
            return st.vel, st.angVel
        h = 0.5 * O.dt
        f, t = O.forces.f(i), O.forces.t(i)
        v = st.vel + f * (h / st.mass) + self.g * h
        inertia = st.inertia
        w = st.angVel + type(st.angVel)(t[0] * h / inertia[0], t[1] * h / inertia[1], t[2] * h / inertia[2])
        return v, w

    def state(self):
        """(unwrapped positions, synchronised velocities, synchronised angular velocities) of every sphere."""
        pos, vel, ang = [], [], []
        for i in range(self.n):
            v, w = self.synced(i)
            pos.append(self.wrap(self.O.bodies[i].state.pos))
            vel.append([float(v[0]), float(v[1]), float(v[2])])
            ang.append([float(w[0]), float(w[1]), float(w[2])])
        return pos, vel, ang

    def __call__(self):
        O = self.O
        if self.offset is None:      # a pre-step
            return
        step = O.iter - self.offset
        if step <= 0 or step > self.params["n_steps"]:
            return
        if self.final_step is not None and step != self.final_step:
            return
        if step == self.final_step:
            self.final = self.state()
        if self.snap_every and step % self.snap_every == 0:
            pos, vel, _ = self.state()
            self.snapshots["times"].append(step * float(O.dt))
            self.snapshots["positions"].append(pos)
            self.snapshots["velocities"].append(vel)
        if step % self.every == 0:
            self.record(step)

    def record(self, step):
        O = self.O
        counts = [0] * self.n
        for I in O.interactions:
            if not I.isReal or I.geom.penetrationDepth <= 0:
                continue
            for k in (I.id1, I.id2):
                if k < self.n:
                    counts[k] += 1
            key = "%d-%d" % tuple(sorted((O.bodies[I.id1].material.id, O.bodies[I.id2].material.id)))
            if key not in self.contacts:
                p = I.phys
                self.contacts[key] = {"ids": [I.id1, I.id2], "kno": float(p.kno), "kso": float(p.kso),
                                      "betan": float(p.betan), "betas": float(p.betas),
                                      "tan_phi": float(p.tangensOfFrictionAngle),
                                      "refR1": float(I.geom.refR1), "refR2": float(I.geom.refR2)}
        row = [str(step)]
        if self.ke:
            ke = 0.0
            for i in self.free:
                st = O.bodies[i].state
                v, w = self.synced(i)
                inertia = st.inertia
                ke += 0.5 * float(st.mass) * float(v.squaredNorm()) + 0.5 * sum(
                    float(inertia[k]) * float(w[k]) ** 2 for k in range(3))
            row.append(repr(ke))
        if self.coord:
            zsum = sum(counts[i] for i in self.free)
            row.append(repr(zsum / len(self.free)) if self.free else "nan")
        for b in self.bodies:
            f = O.forces.f(b)
            row += [repr(float(f[0])), repr(float(f[1])), repr(float(f[2])), str(counts[b])]
            if self.states:
                st = O.bodies[b].state
                v, w = self.synced(b)
                row += [repr(float(c)) for c in self.wrap(st.pos) + [v[0], v[1], v[2], w[0], w[1], w[2]]]
        self.out.write(",".join(row) + "\n")
        self.out.flush()
        self.rows += 1


class Reporter:
    """Prints the scene step reached (one line, flushed: dragbench reads the log while YADE runs); called by
    a PyRunner every progress_every steps.  It reads no state, so it cannot change the run."""

    def __init__(self, O, params):
        self.O, self.n_steps, self.dt = O, int(params["n_steps"]), float(params["dt"])
        self.offset = None

    def __call__(self):
        if self.offset is None:      # the pre-steps
            return
        step = self.O.iter - self.offset
        if 0 < step <= self.n_steps:
            log("step %d of %d (t = %.6g s)" % (step, self.n_steps, step * self.dt))


class Guard:
    """Ends a diverging run at once: writes DIVERGED and exits with status 4 (see the header)."""

    def __init__(self, O, params):
        self.O = O
        self.limit = float(params["divergence"]["kinetic_energy"])
        self.overlap = float(params["divergence"]["overlap_fraction"])
        self.path = params["files"]["diverged"]
        self.offset = None

    def __call__(self):
        from yade import _utils, utils

        if self.offset is None:      # the pre-steps
            return
        ke = float(utils.kineticEnergy())
        reason = ""
        if not math.isfinite(ke):
            reason = "non-finite kinetic energy"
        elif ke > self.limit:
            reason = "kinetic energy %r J above the divergence limit %r J" % (ke, self.limit)
        elif any(I.isReal for I in self.O.interactions):
            ratio = float(_utils.maxOverlapRatio())
            if not math.isfinite(ratio) or ratio > self.overlap:
                reason = "overlap ratio %r above %r" % (ratio, self.overlap)
        if reason:
            step = self.O.iter - self.offset
            with open(self.path, "w") as fh:
                fh.write("%d %s\n" % (step, reason))
            log("DIVERGED at step %d: %s" % (step, reason))
            sys.stdout.flush()
            os._exit(4)


def save_state(O):
    """Copies of (pos, ori, vel, angVel) of every body, to undo a step's integration (the attributes are
    live references into the state, so they are copied)."""
    out = []
    for b in O.bodies:
        st = b.state
        out.append(tuple(type(x)(x) for x in (st.pos, st.ori, st.vel, st.angVel)))
    return out


def restore_state(O, saved):
    for b, (pos, ori, vel, ang) in zip(O.bodies, saved):
        b.state.pos, b.state.ori, b.state.vel, b.state.angVel = pos, ori, vel, ang


def force_only_step(O):
    """One step whose integration is undone: the forces (and contact histories) of the current positions.

    NewtonIntegrator stays alive (with it dead, YADE 2023.02a keeps accumulating the per-thread force
    buffers from step to step, measured); the positions and velocities it wrote are restored.
    """
    saved = save_state(O)
    O.step()
    restore_state(O, saved)


def load_history(params, n_spheres):
    """The contact-history hand-over (adapters/yade/params.py history_arrays) named by params["history"], or
    None: its SHA-256 and array shapes checked before anything uses it."""
    import hashlib
    import io
    import numpy as np

    entry = params.get("history")
    if not entry:
        return None
    with open(entry["file"], "rb") as fh:
        data = fh.read()
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise RuntimeError("%s: SHA-256 differs from the one params.json records" % entry["file"])
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        out = {k: z[k] for k in ("ids", "shear", "force", "torque")}
    m = int(entry["springs"])
    shapes = {"ids": (m, 2), "shear": (m, 3), "force": (n_spheres, 3), "torque": (n_spheres, 3)}
    for k, shape in shapes.items():
        if out[k].shape != shape or not np.all(np.isfinite(out[k])):
            raise RuntimeError("%s: %s of shape %s (expected %s, finite)" % (entry["file"], k, out[k].shape, shape))
    return out


#: a handed-over spring within this fraction of YADE's mu F_n at step 0 is taken as sliding (at its cap) in the
#: reference engine: the two codes' damped normal forces differ by ~1e-12 relative (measured 1.4e-12 on the
#: ci-tiny bed), so a capped spring may fall just inside YADE's cap
SLIDING_TOLERANCE = 1e-9


def preset_history(O, history):
    """Preset every contact at t = 0 so that after scene step 0's InteractionLoop its shearElastic is the
    handed-over spring T (0 for a contact the reference engine had no spring for); RuntimeError when a
    handed-over contact is not a real YADE interaction at x_0.

    Step 0 evaluates x_0 again, after the force-only step that made the interactions: the Law2 sets
    shearElastic <- rotate(P) - k_s v_t dt (pkg/dem/HertzMindlin.cpp, Law2_ScGeom_MindlinPhys_Mindlin::go),
    with ScGeom::rotate(P) = P - P x o - P x (theta n) (pkg/dem/ScGeom.cpp): o = n_prev x n = 0 at the same
    positions, theta = dt/2 n.(w1 + w2) with the spins of v_{-1/2}.  So P solves (I + [a]x) P = T - S with
    a = theta n and S = -k_s v_t dt, the increment of step 0:
        P = q - (a x q)/(1 + |a|^2) + (a x (a x q))/(1 + |a|^2),   q = T - S
    ((I + A)^-1 = I - (A - A^2)/(1 + |a|^2) for A = [a]x, since A^3 = -|a|^2 A).  S is measured by a
    force-only step from zero springs with the friction cap lifted (tangensOfFrictionAngle = inf for that
    step), so a contact whose increment alone exceeds mu F_n is measured too.  T's sign follows YADE's
    order of the contact: shearElastic acts on id2 (see history_arrays).

    Two cases follow the reference engine's step rather than its stored spring.  A spring at its Coulomb
    limit (within SLIDING_TOLERANCE) is preset just outside it, so YADE's |Fs| > mu F_n test caps it as the
    reference engine did, with no viscous part (inside, by round-off, YADE would add c_s v_t: 27 N on a
    2 N contact of the ci-tiny bed).  A contact with no spring there (its damped normal force clamped to 0,
    which caps the spring to 0) is left at zero: step 0's increment is then capped to 0 as well."""
    from yade.minieigenHP import Vector3

    real = {}
    for I in O.interactions:
        if I.isReal:
            real[(min(I.id1, I.id2), max(I.id1, I.id2))] = I
    targets, missing = {}, []
    for (a, b), s in zip(history["ids"].tolist(), history["shear"].tolist()):
        I = real.get((min(a, b), max(a, b)))
        if I is None:
            missing.append((a, b))
            continue
        sign = 1.0 if I.id2 == b else -1.0
        targets[(min(a, b), max(a, b))] = Vector3(sign * s[0], sign * s[1], sign * s[2])
    if missing:
        raise RuntimeError("%d handed-over springs have no YADE contact at the start state (first: bodies %d-%d)"
                           % (len(missing), missing[0][0], missing[0][1]))
    caps = {}
    for key, I in real.items():
        I.phys.shearElastic = Vector3(0, 0, 0)
        caps[key] = I.phys.tangensOfFrictionAngle
        I.phys.tangensOfFrictionAngle = float("inf")
    force_only_step(O)
    sliding = 0
    for key, I in real.items():
        I.phys.tangensOfFrictionAngle = caps[key]
        target = targets.get(key)
        if target is None:
            # no spring in the reference engine: apart there, or its damped normal force clamped to 0, which
            # capped the spring to 0 and left no tangential force.  A preset giving exactly 0 would fail YADE's
            # |Fs| > mu Fn test and add a viscous force at F_n = 0; from zero the step's increment S is capped
            I.phys.shearElastic = Vector3(0, 0, 0)
            continue
        limit = caps[key] * I.phys.normalForce.norm()     # mu F_n at step 0: the same x_0 and v_{-1/2}
        if target.squaredNorm() >= (limit * (1.0 - SLIDING_TOLERANCE)) ** 2:
            # sliding in the reference engine (spring at its cap, no viscous part): put outside the cap, so
            # that YADE's test sees it sliding and caps it to its mu F_n rather than add a viscous part because
            # its F_n came out a few 1e-12 above the reference engine's
            target = target * (1.0 + SLIDING_TOLERANCE)
            sliding += 1
        q = target - Vector3(I.phys.shearElastic)
        n = Vector3(I.geom.normal)
        w = O.bodies[I.id1].state.angVel + O.bodies[I.id2].state.angVel
        a = n * (0.5 * O.dt * n.dot(w))
        I.phys.shearElastic = q + (a.cross(a.cross(q)) - a.cross(q)) / (1.0 + a.squaredNorm())
    log("history: preset %d springs (%d contacts at t = 0, %d at their Coulomb limit)"
        % (len(targets), len(real), sliding))


def pre_step(O, roles, history=None):
    """Start the leap-frog from the scene's v(0): returns O.iter of scene step 0.

    1. A force-only step at x_0 gives a_0; free bodies then get v_{-1/2} = v_0 - dt/2 a_0.  With a
       contact-history hand-over a_0 comes from the reference engine's force and torque at that state
       instead (its F(x_0) from the carried springs, and so its own v_{-1/2}).
    2. Scene step 0 evaluates forces at x_0 again and would add a shear increment S_2 = -k_s Δu(v_{-1/2}) to
       contacts present at t = 0.  The other engines' evaluation at t = 0 leaves the springs untouched (as
       LAMMPS/LIGGGHTS set-up does), so a second force-only step from zero history measures S_2 and the
       history is preset to -S_2: after step 0's InteractionLoop it is exactly 0, as in the other engines;
       with a hand-over, it is the handed-over spring (preset_history).
    """
    from yade.minieigenHP import Vector3
    force_only_step(O)
    has_contacts = any(I.isReal for I in O.interactions)
    h = 0.5 * O.dt
    g = O.engines[-1].gravity
    for i, r in enumerate(roles):
        if int(r) != 0:
            continue
        st = O.bodies[i].state
        if history is None:
            f, t = O.forces.f(i), O.forces.t(i)
        else:
            f, t = Vector3(*history["force"][i].tolist()), Vector3(*history["torque"][i].tolist())
        st.vel = st.vel - f * (h / st.mass) - g * h
        inertia = st.inertia
        st.angVel = st.angVel - Vector3(t[0] * h / inertia[0], t[1] * h / inertia[1], t[2] * h / inertia[2])
    if history is not None:
        preset_history(O, history)
    elif has_contacts:
        for I in O.interactions:
            if I.isReal:
                I.phys.shearElastic = Vector3(0, 0, 0)
        force_only_step(O)
        for I in O.interactions:
            if I.isReal:
                I.phys.shearElastic = -I.phys.shearElastic
    return O.iter


def main(argv):
    import numpy as np
    import __main__

    if len(argv) != 1:
        raise SystemExit("usage: yade -n -x driver.py params.json")
    with open(argv[0]) as fh:
        params = json.load(fh)
    files = params["files"]
    with np.load(files["particles"]) as z:
        arrays = {k: z[k] for k in z.files}
    for stale in (files["done"], files["timeseries"], files["contacts"], files["snapshots"], files["diverged"]):
        if os.path.exists(stale):
            os.unlink(stale)
    O = build(params, arrays)
    n_steps = int(params["n_steps"])
    log("built %d spheres, %d walls, periodic=%s, dt=%r, n_steps=%d"
        % (len(arrays["radii"]), len(params["walls"]), params["cell"] is not None, params["dt"], n_steps))
    with open(files["timeseries"], "w") as out:
        sampler = Sampler(O, params, arrays["role"], out)
        __main__._dragbench_sample = sampler
        guard = Guard(O, params)
        __main__._dragbench_guard = guard
        reporter = Reporter(O, params)
        __main__._dragbench_progress = reporter
        sampler.offset = pre_step(O, arrays["role"], load_history(params, len(arrays["radii"])))
        guard.offset = reporter.offset = sampler.offset
        runner = O.engines[3]
        runner.iterLast = O.iter      # sample every sample_every steps counted from scene step 0
        O.engines[4].iterLast = O.iter
        O.engines[5].iterLast = O.iter
        O.run(n_steps, True)
        # one more step whose sampler call sees x_n and F(x_n): the last sample (if due) and the final state
        runner.iterPeriod, runner.iterLast = 1, O.iter - 1
        sampler.final_step = n_steps
        force_only_step(O)
        final = sampler.final
    arrays_out = {k: np.asarray(v, dtype=float) for k, v in sampler.snapshots.items() if sampler.snapshots["times"]}
    for key, value in zip(("final_positions", "final_velocities", "final_angular_velocities"), final):
        arrays_out[key] = np.asarray(value, dtype=float).reshape(-1, 3)
    np.savez(files["snapshots"], **arrays_out)
    with open(files["contacts"], "w") as fh:
        json.dump(sampler.contacts, fh, indent=1, sort_keys=True)
    expected = n_steps // int(params["sample_every"])
    if sampler.rows != expected:
        raise RuntimeError("recorded %d samples, expected %d" % (sampler.rows, expected))
    with open(files["done"], "w") as fh:
        fh.write("DONE %d\n" % n_steps)
    log("DONE %d steps, %d samples" % (n_steps, sampler.rows))


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except SystemExit:
        raise
    except BaseException:
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(3)
    sys.stdout.flush()
