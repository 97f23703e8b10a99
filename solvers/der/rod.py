"""The discrete rod: state, rest shape and lumped masses.

A rod has n_nodes nodes x (n_nodes, 3) [m] and n_edges = n_nodes - 1 edges with twist angles
theta (n_edges,) [rad] measured from a reference frame (d1, d2) (n_edges, 3) carried by time-parallel
transport, with the reference twist ref_twist (n_nodes,) [rad] at interior nodes. The generalised
coordinate q = (x_0, theta_0, x_1, theta_1, ..., x_{n-1}) has 4 n_nodes - 1 entries; see
:mod:`solvers.der._kernels` for the layout.
"""
from __future__ import annotations

import numpy as np

from . import _kernels as K
from .errors import DERParameterError
from .params import RodMaterial

_AVERAGED = np.zeros((0, 4))   # the kernels' kre for the averaged bending form


def dof_node(i: int) -> slice:
    """Slice of q holding node i's position."""
    return slice(4 * i, 4 * i + 3)


def dof_edge(j: int) -> int:
    """Index of q holding edge j's twist angle."""
    return 4 * j + 3


def any_perpendicular(t: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to the unit vector t."""
    a = np.array([1.0, 0.0, 0.0]) if abs(t[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = a - (a @ t) * t
    return u / np.linalg.norm(u)


class Rod:
    """Mutable state of one discrete elastic rod (the hot loops live in numba kernels).

    Attributes (SI): x (n_nodes, 3) [m], theta (n_edges,) [rad], v (n_nodes, 3) [m/s],
    omega (n_edges,) [rad/s], d1, d2, tangent (n_edges, 3), ref_twist (n_nodes,) [rad];
    rest shape l_rest (n_edges,) [m], l_vor (n_nodes,) [m], kappa1_rest, kappa2_rest (n_nodes,) [-],
    twist_rest (n_nodes,) [rad]; masses mass (4 n_nodes - 1,) [kg for positions, kg m^2 for angles].
    kappa_rest_edges (n_nodes, 4) [-] or None: the rest curvatures of material.bending = 'per-edge', per joint
    (kb . m2, -kb . m1 of edge i-1, the same of edge i); None: (kappa1_rest, kappa2_rest) on both edges (a natural
    curvature; set by :meth:`set_rest_to_current` for a rest shape of that form).
    """

    def __init__(self, x, *, material: RodMaterial, d1=None, theta=None, l_rest=None):
        x = np.ascontiguousarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] < 3:
            raise DERParameterError(f"x: must have shape (n_nodes >= 3, 3) [m], got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise DERParameterError("x: must be finite [m], got non-finite entries")
        e = np.diff(x, axis=0)
        le = np.linalg.norm(e, axis=1)
        if np.any(le <= 0):
            raise DERParameterError(f"x: consecutive nodes must be distinct [m], got a zero-length edge "
                                    f"at index {int(np.argmin(le))}")
        self.material = material
        n = x.shape[0]
        self.x = x.copy()
        self.v = np.zeros((n, 3))
        self.theta = np.zeros(n - 1) if theta is None else np.ascontiguousarray(theta, dtype=float).copy()
        self.omega = np.zeros(n - 1)
        self.tangent = e / le[:, None]
        if d1 is None:
            d1 = self._space_parallel_frame(self.tangent)
        self.d1 = np.ascontiguousarray(d1, dtype=float).copy()
        self.d2 = np.cross(self.tangent, self.d1)
        self.ref_twist = np.zeros(n)
        self._recompute_ref_twist()
        self.l_rest = le.copy() if l_rest is None else np.ascontiguousarray(l_rest, dtype=float).copy()
        self.kappa1_rest = np.zeros(n)
        self.kappa2_rest = np.zeros(n)
        self.twist_rest = np.zeros(n)
        self.kappa_rest_edges = None
        self._update_rest_derived()

    # ------------------------------------------------------------------ construction helpers
    @staticmethod
    def _space_parallel_frame(t):
        d1 = np.empty_like(t)
        d1[0] = any_perpendicular(t[0])
        for j in range(1, t.shape[0]):
            u = K._transport(d1[j - 1], t[j - 1], t[j])
            u = u - (u @ t[j]) * t[j]
            d1[j] = u / np.linalg.norm(u)
        return d1

    def _recompute_ref_twist(self):
        """Reference twist from scratch (the angle between transported and actual d1, in (-pi, pi])."""
        d1 = np.empty_like(self.d1)
        d2 = np.empty_like(self.d1)
        t = np.empty_like(self.d1)
        K.update_frames(self.x, self.d1, self.tangent, np.zeros(self.n_nodes), d1, d2, t, self.ref_twist)

    def _update_rest_derived(self):
        n = self.n_nodes
        self.l_vor = np.zeros(n)
        self.l_vor[1:-1] = 0.5 * (self.l_rest[:-1] + self.l_rest[1:])
        m = self.material
        lump = np.zeros(n)
        lump[:-1] += 0.5 * self.l_rest
        lump[1:] += 0.5 * self.l_rest
        mass = np.zeros(4 * n - 1)
        for k in range(3):
            mass[k::4] = m.density * m.area * lump
        mass[3::4] = m.rotational_inertia_per_length * self.l_rest
        self.node_mass = m.density * m.area * lump
        self.mass = mass

    def set_natural_curvature(self, kappa_n: float) -> None:
        """Rest curvature kappa_n [1/m] along m1 at every interior node: integrated 2 tan(kappa_n l / 2)."""
        self.kappa1_rest[:] = 0.0
        self.kappa1_rest[1:-1] = 2.0 * np.tan(0.5 * kappa_n * self.l_vor[1:-1])
        self.kappa2_rest[:] = 0.0
        self.kappa_rest_edges = None

    def set_rest_to_current(self) -> None:
        """Make the present configuration stress free (rest lengths, curvatures and twist)."""
        self.l_rest = np.linalg.norm(np.diff(self.x, axis=0), axis=1)
        self._update_rest_derived()
        k1, k2, tw = self.curvatures()
        self.kappa1_rest, self.kappa2_rest, self.twist_rest = k1, k2, tw
        self.kappa_rest_edges = self.edge_curvatures() if self.material.bending == "per-edge" else None

    def bending_rest(self) -> np.ndarray:
        """The kernels' bending-form argument (solvers.der._kernels.assemble, kre): an empty (0, 4) array for
        material.bending = 'averaged', else the per-edge rest curvatures (n_nodes, 4) [-]."""
        if self.material.bending == "averaged":
            return _AVERAGED
        if self.kappa_rest_edges is not None:
            return self.kappa_rest_edges
        return np.ascontiguousarray(np.column_stack([self.kappa1_rest, self.kappa2_rest, self.kappa1_rest,
                                                     self.kappa2_rest]))

    # ------------------------------------------------------------------ views
    @property
    def n_nodes(self) -> int:
        return self.x.shape[0]

    @property
    def n_edges(self) -> int:
        return self.x.shape[0] - 1

    @property
    def n_dofs(self) -> int:
        return 4 * self.x.shape[0] - 1

    def q(self) -> np.ndarray:
        return self.pack(self.x, self.theta)

    def qdot(self) -> np.ndarray:
        return self.pack(self.v, self.omega)

    @staticmethod
    def pack(x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """q (4 n - 1,) from positions (n, 3) and angles (n - 1,) (a contiguous new array)."""
        n = x.shape[0]
        Q = np.empty((n, 4))
        Q[:, :3] = x
        Q[:-1, 3] = theta
        return Q.reshape(-1)[:-1]

    @staticmethod
    def split(q: np.ndarray):
        """(x (n_nodes, 3), theta (n_edges,)) as contiguous copies of q."""
        n = (q.shape[0] + 1) // 4
        Q = np.empty((n, 4))
        Q.reshape(-1)[:-1] = q
        return np.ascontiguousarray(Q[:, :3]), np.ascontiguousarray(Q[:-1, 3])

    def material_frames(self):
        m1 = np.empty_like(self.d1)
        m2 = np.empty_like(self.d1)
        K.material_frames(self.d1, self.d2, self.theta, m1, m2)
        return m1, m2

    def curvatures(self):
        """(kappa1, kappa2, twist) at interior nodes, (n_nodes,) each, integrated (dimensionless / rad)."""
        n = self.n_nodes
        k1, k2, tw = np.zeros(n), np.zeros(n), np.zeros(n)
        K.curvatures(self.x, self.theta, self.d1, self.d2, self.ref_twist, k1, k2, tw)
        return k1, k2, tw

    def edge_curvatures(self) -> np.ndarray:
        """(n_nodes, 4) per-edge integrated curvatures [-] at interior nodes (kb . m2, -kb . m1 of edge i-1, the same
        of edge i), those of the 'per-edge' bending form."""
        k = np.zeros((self.n_nodes, 4))
        K.edge_curvatures(self.x, self.theta, self.d1, self.d2, k)
        return k

    def elastic_energies(self, twist: bool = True) -> np.ndarray:
        """(stretch, bend, twist) [J] at the present state."""
        m = self.material
        g = np.zeros(self.n_dofs)
        ab = np.zeros((1, 1))
        en = np.zeros(3)
        K.assemble(self.x, self.theta, self.d1, self.d2, self.ref_twist, self.tangent, self.l_rest, self.l_vor,
                   self.kappa1_rest, self.kappa2_rest, self.twist_rest, self.bending_rest(), m.EA, m.EI,
                   m.GJ if twist else 0.0,
                   np.full(self.n_dofs, -1, dtype=np.int64), g, ab, en, np.empty((self.n_edges, 3)), False)
        return en

    def kinetic_energy(self) -> float:
        u = self.qdot()
        return 0.5 * float(np.sum(self.mass * u * u))

    def gravity_energy(self, g: float) -> float:
        return float(g * np.sum(self.node_mass * self.x[:, 2]))

    def max_strain(self) -> float:
        le = np.linalg.norm(np.diff(self.x, axis=0), axis=1)
        return float(np.max(np.abs(le / self.l_rest - 1.0)))

    # ------------------------------------------------------------------ topology changes (injector, belt)
    def append_edge(self, x_new, *, theta_new: float = 0.0, d1_new=None, l_rest_new: float | None = None,
                    v_new=None, kappa1_rest_new: float = 0.0, kappa2_rest_new: float = 0.0) -> None:
        """Add node x_new (3,) [m] after the last node, with a new last edge.

        The new edge's reference director is d1_new (projected on the edge normal plane), or the
        previous last director transported to the new edge. The reference twist at the old last node is
        computed so that the material twist equals the angle difference of the material frames.
        kappa*_rest_new is the rest curvature at the joint that becomes interior (the old last node).
        """
        x_new = np.asarray(x_new, dtype=float)
        e = x_new - self.x[-1]
        le = float(np.linalg.norm(e))
        t = e / le
        if d1_new is None:
            u = K._transport(self.d1[-1], self.tangent[-1], t)
        else:
            u = np.asarray(d1_new, dtype=float)
        u = u - (u @ t) * t
        u = u / np.linalg.norm(u)
        # np.concatenate and the compiled cross product: np.vstack and np.cross cost ~10x more on 3-vectors, and
        # this runs at every injection of a belt run
        def row(a, r):
            return np.concatenate((a, np.reshape(r, (1, 3))))
        self.x = row(self.x, x_new)
        self.v = row(self.v, np.zeros(3) if v_new is None else v_new)
        self.theta = np.append(self.theta, theta_new)
        self.omega = np.append(self.omega, 0.0)
        self.tangent = row(self.tangent, t)
        self.d1 = row(self.d1, u)
        self.d2 = row(self.d2, K._cross(t, u))
        # reference twist at the old last node
        w = K._transport(self.d1[-2], self.tangent[-2], t)
        rt = float(np.arctan2(t @ K._cross(w, u), w @ u))
        self.ref_twist = np.append(self.ref_twist, 0.0)
        self.ref_twist[-2] = rt
        self.l_rest = np.append(self.l_rest, le if l_rest_new is None else l_rest_new)
        self.kappa1_rest = np.append(self.kappa1_rest, 0.0)
        self.kappa2_rest = np.append(self.kappa2_rest, 0.0)
        self.twist_rest = np.append(self.twist_rest, 0.0)
        self.kappa1_rest[-2] = kappa1_rest_new
        self.kappa2_rest[-2] = kappa2_rest_new
        if self.kappa_rest_edges is not None:
            self.kappa_rest_edges = np.vstack([self.kappa_rest_edges, np.zeros(4)])
            self.kappa_rest_edges[-2] = (kappa1_rest_new, kappa2_rest_new, kappa1_rest_new, kappa2_rest_new)
        self._update_rest_derived()

    def drop_first(self, k: int) -> None:
        """Remove the first k nodes and edges (they leave the model; the caller keeps what it needs)."""
        if k <= 0:
            return
        if self.n_nodes - k < 3:
            raise DERParameterError(f"k: must leave at least 3 nodes [-], got {k} of {self.n_nodes}")
        for name in ("x", "v", "theta", "omega", "tangent", "d1", "d2", "l_rest", "ref_twist",
                     "kappa1_rest", "kappa2_rest", "twist_rest"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[k:]))
        self.ref_twist[0] = 0.0
        self.kappa1_rest[0] = self.kappa2_rest[0] = self.twist_rest[0] = 0.0
        if self.kappa_rest_edges is not None:
            self.kappa_rest_edges = np.ascontiguousarray(self.kappa_rest_edges[k:])
            self.kappa_rest_edges[0] = 0.0
        self._update_rest_derived()


def straight_rod(start, direction, length: float, n_edges: int, *, material: RodMaterial,
                 clamp_offset: bool = False, d1=None) -> Rod:
    """A straight rod of n_edges edges from start (3,) [m] along direction (3,).

    clamp_offset=True builds the clamped-cantilever convention used throughout: the first edge (the
    clamp) straddles ``start``, so node 1 sits at dl/2 past it and the free length start -> tip is
    ``length`` = (n_edges - 1/2) dl. This makes the discrete cantilever second-order accurate in dl.
    """
    if not isinstance(n_edges, (int, np.integer)) or n_edges < 2:
        raise DERParameterError(f"n_edges: must be an integer in [2, inf) [-], got {n_edges!r}")
    if not (np.isfinite(length) and length > 0):
        raise DERParameterError(f"length: must be a finite number in (0, inf) [m], got {length!r}")
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    start = np.asarray(start, dtype=float)
    if clamp_offset:
        dl = length / (n_edges - 0.5)
        s = (np.arange(n_edges + 1) - 0.5) * dl
    else:
        dl = length / n_edges
        s = np.arange(n_edges + 1) * dl
    x = start[None, :] + s[:, None] * d[None, :]
    if d1 is not None:
        d1 = np.tile(np.asarray(d1, dtype=float), (n_edges, 1))
    return Rod(x, material=material, d1=d1)
