"""The named structures the compiled kernel passes around, instead of dozens of positional arrays.

Each is a ``namedtuple`` (Numba passes them by value; the arrays inside are shared, so the kernel updates
them in place).  An absent physical term is a ``None`` field: Numba types the structure with that field as
``none``, and the kernel's small helpers (``reference_engine.forces.row3`` and friends) pick their
implementation by that type, so no code for the term is generated.  Adding a term means adding a field here
and reading it where it acts.

Fields, all SI:

``Bodies`` — one row per body
    pos, vel (N, 3); omega (N, 3) or None (no rotation); radius (N,); mass (N,) true mass where free,
    +inf for frozen and kinematic bodies (so m* against them is the free body's mass); inv_mass,
    inv_inertia (N,) 0 where not free; role (N,) 0 free, 1 frozen, 2 kinematic; force (N, 3), torque (N, 3)
    or None (no rotation): the accumulators of the current state; contacts (N,) int: contact counts, written
    only by ``forces.count_contacts`` (on demand: the force pass does not count); gravity (3,) or None.
``Pairs`` — the Verlet list and what each entry carries
    i, j (P,) int32 with i < j; kn (P,) K_n = (4/3)E*√R* (Eq. 2); kt (P,) 8G*√R* (Eq. 5); cn (P,) α√(m*K_n)
    (Eq. 3 without δ^{1/4}) or None (elastic); mu (P,); material, alpha: None, or — in a scene of one material —
    (E*, G*, μ) (3,) and (α,) (1,) (alpha None: elastic) of that material, and then kn, kt, cn, mu are None:
    the pass computes each contact's constants from R* and m* of its two bodies instead of reading four stored
    ones (the list carries 4 numbers less per entry; ``reference_engine.forces.listed_constants``); history (P, 3)
    tangential state or None (no
    friction); in_contact (P,) uint8 or None (no friction): 1 where the entry was in contact in the last
    force pass — every row of ``history`` that is not zero has it set (see ``contact_flags``), so the pass
    forgets the history of the entries whose contact has just opened without reading the others;
    blocks (T + 2,) int64: entries blocks[t] ≤ k < blocks[t + 1] touch only bodies of slab t (t < T, one per
    thread), blocks[T] ≤ k < blocks[T + 1] are the pairs across slabs; built_at (N, 3)
    positions at the last rebuild; skin: the list's margin [m].
``Planes`` — fixed planes (or the whole structure None: no planes)
    point, normal (Q, 3); kn, kt, cn (or None), mu (N·Q,) per (body, plane) row i·Q + q with R* = r and
    m* = m; history (N·Q, 3) or None (no friction).
``Law`` — the contact law's switches
    ct_ratio C_t/C_n or None (no tangential damping); clamp (F_n ≥ 0); spring_total (LIGGGHTS' total
    displacement spring, else YADE's incremental one); cap_total (Coulomb cap on elastic + viscous force,
    else on the elastic part); radius_arm (the contact point's rotational velocity ω × (r n) with the full
    radius, as LAMMPS pair_granular, else with r − δ/2, the torque arm); twist (the incremental spring's stored
    force also turns about n by ½Δt n·(ω_i + ω_j), YADE's ScGeom::rotate); dt [s].
    The five boolean switches are also part of the structure's *type*: ``Law(...)`` returns an instance of the
    subclass for its combination (``Law.SWITCHES`` names them, ``type(law).switches`` holds them), and Numba
    types a namedtuple by its class, so each combination compiles on its own and
    ``reference_engine.forces.switches`` reads them as constants — a switched-off branch leaves no code, and
    the batched contact loop vectorises without computing both sides of each switch.
``Box`` — the periodic cell
    lengths (3,), periodic (3,) bool.
"""
from __future__ import annotations

import itertools
from collections import namedtuple

__all__ = ["Bodies", "Pairs", "Planes", "Law", "Box", "contact_flags"]

Bodies = namedtuple("Bodies", ["pos", "vel", "omega", "radius", "mass", "inv_mass", "inv_inertia", "role",
                               "force", "torque", "contacts", "gravity"])
Pairs = namedtuple("Pairs", ["i", "j", "kn", "kt", "cn", "mu", "material", "alpha", "history", "in_contact",
                             "blocks", "built_at", "skin"])
Planes = namedtuple("Planes", ["point", "normal", "kn", "kt", "cn", "mu", "history"])
_LawFields = namedtuple("Law", ["ct_ratio", "clamp", "spring_total", "cap_total", "radius_arm", "twist", "dt"])


class Law(_LawFields):
    """The contact law (see the module docstring); an instance's class fixes its switches (see ``switches``)."""
    __slots__ = ()
    SWITCHES = ("clamp", "spring_total", "cap_total", "radius_arm", "twist")
    switches: tuple = ()         # set on each combination's subclass

    def __new__(cls, ct_ratio, clamp, spring_total, cap_total, radius_arm, twist, dt):
        key = (bool(clamp), bool(spring_total), bool(cap_total), bool(radius_arm), bool(twist))
        return _LawFields.__new__(_LAW_CLASSES[key], ct_ratio, *key, dt)

    @classmethod
    def _make(cls, iterable):
        # namedtuple's _make (and so _replace) bypasses __new__: route it through, so a changed switch
        # also changes the class
        return Law(*iterable)

    def _replace(self, **changes):
        return Law(**{**self._asdict(), **changes})

    def __reduce__(self):
        return Law, tuple(self)


def _law_class(key: tuple) -> type:
    name = "Law_" + "_".join(n for n, on in zip(Law.SWITCHES, key) if on) if any(key) else "Law_plain"
    cls = type(name, (Law,), {"__slots__": (), "switches": key, "__module__": __name__})
    cls.__qualname__ = name
    globals()[name] = cls       # importable by name: Numba's cache index pickles the type with its class
    return cls


_LAW_CLASSES = {key: _law_class(key) for key in itertools.product((False, True), repeat=len(Law.SWITCHES))}
Box = namedtuple("Box", ["lengths", "periodic"])


def contact_flags(history):
    """``Pairs.in_contact`` for a list whose tangential state is ``history`` (None: None): 1 where a row is not
    zero.  An entry in contact with a zero state gets 0, which changes nothing: if it opens, its zero state
    needs no forgetting, and if it stays in contact the next pass sets its flag."""
    import numpy as np

    return None if history is None else np.any(history != 0, axis=1).astype(np.uint8)
