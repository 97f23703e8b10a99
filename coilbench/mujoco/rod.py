"""Index bookkeeping and state readout for a MuJoCo 4.x 1D-flexcomp rod named 'rod'.

MuJoCo builds one body ``rod_<i>`` per vertex (3 slide joints along x, y, z) and one twist hinge per
unclamped edge (``rod_twist_<e>`` for e = 0..n_edges-2 and ``rod_twist`` for the last edge). The twist
hinge's qpos is the edge's material angle relative to a time-parallel reference frame kept in
``d.plastic``; after the n_edges reference frames (6 numbers each) come the n_edges-1 reference twists
of the interior vertices.
"""
from __future__ import annotations

import numpy as np


class RodIndex:
    """Addresses into qpos/qvel for the vertices and twist joints of flexcomp ``name``.

    vert_qadr (n_nodes, 3), vert_dadr (n_nodes, 3): qpos/qvel addresses of each vertex's x, y, z slides
    (-1 for a vertex pinned to a body). twist_qadr (n_edges,), twist_dadr (n_edges,): of each edge's twist
    hinge (-1 if clamped). twist_jnt (n_edges,): joint ids (-1 if clamped). body (n_nodes,): body ids.
    """

    def __init__(self, m, name: str = "rod"):
        import mujoco
        self.m = m
        fid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, name)
        if fid < 0:
            raise ValueError(f"model has no flex named {name!r}")
        self.flex = fid
        self.n_nodes = int(m.flex_vertnum[fid])
        self.n_edges = self.n_nodes - 1
        adr = int(m.flex_vertadr[fid])
        self.body = np.array(m.flex_vertbodyid[adr:adr + self.n_nodes], dtype=int)
        self.vert_qadr = -np.ones((self.n_nodes, 3), dtype=int)
        self.vert_dadr = -np.ones((self.n_nodes, 3), dtype=int)
        for i, b in enumerate(self.body):
            if m.body_jntnum[b] == 3:
                j0 = m.body_jntadr[b]
                self.vert_qadr[i] = m.jnt_qposadr[j0:j0 + 3]
                self.vert_dadr[i] = m.jnt_dofadr[j0:j0 + 3]
        self.twist_jnt = -np.ones(self.n_edges, dtype=int)
        for e in range(self.n_edges):
            jn = f"{name}_twist" if e == self.n_edges - 1 else f"{name}_twist_{e}"
            self.twist_jnt[e] = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jn)
        ok = self.twist_jnt >= 0
        self.twist_qadr = np.where(ok, m.jnt_qposadr[np.maximum(self.twist_jnt, 0)], -1)
        self.twist_dadr = np.where(ok, m.jnt_dofadr[np.maximum(self.twist_jnt, 0)], -1)
        self.plastic_adr = int(m.flex_plasticadr[fid]) if hasattr(m, "flex_plasticadr") else -1
        self.rest_positions = np.array(m.body_pos[self.body], dtype=float)   # qpos0 vertex positions

    def positions(self, d) -> np.ndarray:
        """Vertex positions (n_nodes, 3) [m] at the current d.time.

        Computed from qpos (rest position + slide displacements): ``d.flexvert_xpos`` is filled by the
        kinematics at the start of ``mj_step`` and so lags one step behind after it."""
        adr = int(self.m.flex_vertadr[self.flex])
        x = np.array(d.flexvert_xpos[adr:adr + self.n_nodes], dtype=float)
        ok = self.vert_qadr[:, 0] >= 0
        x[ok] = self.rest_positions[ok] + d.qpos[self.vert_qadr[ok]]
        return x

    def twist(self, d) -> np.ndarray:
        """Material angle of each edge relative to its reference frame (n_edges,) [rad]; 0 if clamped."""
        th = np.zeros(self.n_edges)
        ok = self.twist_qadr >= 0
        th[ok] = d.qpos[self.twist_qadr[ok]]
        return th

    def reference_twist(self, d) -> np.ndarray:
        """Reference twist of each interior vertex (n_nodes-2... i.e. n_edges-1,) [rad] from d.plastic."""
        if self.plastic_adr < 0:
            return np.zeros(self.n_edges - 1)
        a = self.plastic_adr + 6 * self.n_edges
        return np.array(d.plastic[a:a + self.n_edges - 1], dtype=float)

    def vertex_twist(self, d) -> np.ndarray:
        """Discrete twist at each interior vertex, theta_{e+1} - theta_e + reference twist, (n_edges-1,) [rad]."""
        th = self.twist(d)
        return np.diff(th) + self.reference_twist(d)

    def set_start_pose(self, d, points: np.ndarray) -> None:
        """Place the free vertices at ``points`` (n_nodes, 3) [m] by their slide joints."""
        ok = self.vert_qadr[:, 0] >= 0
        d.qpos[self.vert_qadr[ok].ravel()] = (points[ok] - self.rest_positions[ok]).ravel()


def curvature_vectors(x: np.ndarray) -> np.ndarray:
    """Discrete curvature binormal-based curvature vectors at the interior vertices of a polyline.

    x (n_nodes, 3) [m] -> (n_nodes-2, 3) [1/m]: the vector kappa * N (pointing to the centre of curvature),
    with kappa = 2 tan(phi/2) / l_bar (the DER definition, l_bar the mean of the two edge lengths).
    """
    e = np.diff(x, axis=0)
    le = np.linalg.norm(e, axis=1)
    t = e / le[:, None]
    t0, t1 = t[:-1], t[1:]
    kb = 2.0 * np.cross(t0, t1) / (1.0 + np.sum(t0 * t1, axis=1))[:, None]   # |kb| = 2 tan(phi/2)
    lbar = 0.5 * (le[:-1] + le[1:])
    # N direction: (t1 - t0) normalised; magnitude |kb| / lbar
    dt = t1 - t0
    nd = np.linalg.norm(dt, axis=1)
    n = np.where(nd[:, None] > 0, dt / np.maximum(nd, 1e-300)[:, None], 0.0)
    return n * (np.linalg.norm(kb, axis=1) / lbar)[:, None]
