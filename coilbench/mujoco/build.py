"""Generate MuJoCo 4.x models (MJCF text) from a scene, by templating the files in ``models/``.

The templates are read with ElementTree, ``<include file="scene.xml"/>`` is inlined (so a generated model
is one self-contained file), and the resolved settings (:class:`~coilbench.mujoco.settings.MujocoSettings`)
are written into the option, belt and flexcomp elements. Units are SI. The geometry conventions:

- belt scenes: the nozzle is at (0, 0, H); the belt plane z = 0 moves along +x at vb. The rod is built as
  a vertical line: vertex 0 is the free tip, vertex ``i_nozzle`` sits at the nozzle at t = 0, and the
  vertices above it are held by the feeder (see :mod:`coilbench.mujoco.belt`). A natural curvature kappa_n
  is the rest shape (a planar arc in the x-z plane whose curvature vector at the nozzle points along +x,
  the DER's convention); the initial pose is straight (qpos), see :class:`RodLayout`.
- cantilever scenes: the rod is clamped at (0, 0, z0) along +x by ``<pin id="0 1"/>``.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .settings import MujocoSettings

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
CANTILEVER_HEIGHT = 0.3   # [m] height of the cantilever's clamp above the (unused) belt plane
#: Contact impedance (dmin, dmax, width [m]): the stiff end of MuJoCo's range, as for the edge constraints;
#: with the default (0.9, 0.95) soft static friction lets a rod stuck on the belt creep (measured 9e-3 v).
CONTACT_SOLIMP = "0.99 0.999 0.0001"


def template_path(name: str) -> Path:
    return MODELS_DIR / f"{name}.xml"


def _load_template(name: str) -> ET.Element:
    root = ET.parse(template_path(name)).getroot()
    # inline <include file="..."/> (one level, as used by the templates)
    for i, child in enumerate(list(root)):
        if child.tag == "include":
            inc = ET.parse(MODELS_DIR / child.get("file")).getroot()
            root.remove(child)
            for j, sub in enumerate(list(inc)):
                existing = root.find(sub.tag)
                if existing is not None and sub.tag in ("worldbody", "asset", "visual"):
                    for k, el in enumerate(list(sub)):
                        existing.insert(k, el)
                else:
                    root.insert(i + j, sub)
    return root


def _fmt(x: float) -> str:
    return f"{x:.9g}"


def _vec(a) -> str:
    return " ".join(_fmt(float(v)) for v in np.ravel(a))


@dataclass(frozen=True, kw_only=True)
class RodLayout:
    """Geometry of a generated rod.

    rest_points (n_nodes, 3) [m]: the rest (stress-free) shape, MuJoCo's qpos0 vertex positions.
    start_points (n_nodes, 3) [m]: the pose at t = 0.
    dl [m]: segment length. i_nozzle: index of the vertex at the nozzle at t = 0 (belt), else -1.
    n_nodes: number of vertices.
    """
    rest_points: np.ndarray
    start_points: np.ndarray
    dl: float
    i_nozzle: int
    kappa: float = 0.0

    @property
    def n_nodes(self) -> int:
        return len(self.rest_points)

    def window(self, lo: int, hi: int, *, i_nozzle: int) -> "RodLayout":
        """Vertices lo .. hi-1 as a rod of their own, i_nozzle in its indices. The rest shape is the rest
        shape's piece, placed with its first edge as the whole rod's first edge (along +z, curving towards +x,
        at the height of vertex lo's line): a straight rest shape is unchanged, and a curved one gets the same
        rest frames as the whole rod's first vertices, so that its rest curvature has the same material
        components (MuJoCo derives the rest frames from the first edge of the rest shape)."""
        if lo == 0:
            rest = self.rest_points[:hi]
        elif self.kappa > 0:
            rest = arc_points(hi - lo, self.dl, self.kappa) + [0.0, 0.0, self.rest_points[0, 2] + lo * self.dl]
        else:
            rest = self.rest_points[lo:hi]
        return RodLayout(rest_points=rest, start_points=self.start_points[lo:hi], dl=self.dl, i_nozzle=i_nozzle,
                         kappa=self.kappa)


def arc_points(n_nodes: int, dl: float, kappa: float) -> np.ndarray:
    """A planar rod of ``n_nodes`` vertices with curvature ``kappa`` [1/m] in the x-z plane, starting at
    vertex 0 = (0, 0, 0) with tangent +z and curving towards +x: the curvature vector (dT/ds) is +x where
    the tangent is vertical. Each edge has length dl [m] (turning angle per vertex 2 asin(kappa dl / 2)).
    Returns (n_nodes, 3) [m].

    Anchoring the arc at vertex 0 with a vertical tangent matters in MuJoCo: after a reset the reference
    frames are transported from the first edge's rest tangent to its current one, so a straight vertical
    start pose inherits the rest frames unrotated, and the rest curvature points along +x on every vertex.
    """
    if kappa * dl > 1.9:
        raise ValueError(f"kappa: must be < 1.9/dl = {1.9 / dl:.4g} [1/m], got {kappa!r}")
    turn = 2.0 * math.asin(0.5 * kappa * dl)
    phi = (np.arange(n_nodes - 1) + 0.5) * turn
    steps = dl * np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], axis=1)
    return np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])


def smooth_perturbation(n_free_nodes: int, amplitude: float, seed: int) -> np.ndarray:
    """The DER's symmetry-breaking field (solvers.der.belt.smooth_lateral_field, which the DER uses), (n, 2) [m]:
    in x and in y, a sum of the first three sine modes sin(k pi u), u = i / (n - 1) from the tip (u = 0) to
    the nozzle (u = 1), with standard-normal weights drawn from ``default_rng(seed)`` in the DER's order (x
    then y), each scaled so that its largest absolute value is ``amplitude``. Both mirror symmetries (x-z and
    y-z) are broken, and the same seed gives the same shape in both backends (the DER applies it to its nodes
    from the belt to the nozzle, MuJoCo to its free vertices from the tip to the nozzle)."""
    from solvers.der.belt import smooth_lateral_field
    return smooth_lateral_field(n_free_nodes, amplitude, np.random.default_rng(seed))


def perturbed_free_rod(line: np.ndarray, dl: float, amplitude: float, seed: int) -> np.ndarray:
    """The free part of a belt rod at t = 0, (n, 3) [m]: ``line`` (n, 3) is the vertical free rod ordered from
    the tip (index 0) to the nozzle (index n - 1), edges dl [m]. The DER's smooth seeded lateral field
    (:func:`smooth_perturbation`, peak ``amplitude`` [m]) is added in x and y, and the heights are re-spaced
    from the nozzle down so that every edge keeps its length dl (adding the field to a vertical line would
    stretch the edges by O((3 pi amplitude / H)^2 / 2): 4 % on a 6.6 cm rod). Used by both MuJoCo generators
    (4.x flexcomp and the 3.x cable), so that one seed gives one start shape in the DER and both."""
    start = np.array(line, dtype=float)
    n_free = len(start) - 1
    start[:, :2] += smooth_perturbation(n_free + 1, amplitude, seed)
    for i in range(n_free - 1, -1, -1):
        dxy2 = float(np.sum((start[i, :2] - start[i + 1, :2]) ** 2))
        if dxy2 >= dl * dl:
            from ..schema import ConfigError
            raise ConfigError(f"run.perturbation: must tilt no edge of the {n_free}-edge free rod past horizontal "
                              f"[m], got {amplitude!r} (lateral step {math.sqrt(dxy2):.3g} m > dl = {dl:g} m)")
        start[i, 2] = start[i + 1, 2] - math.sqrt(dl * dl - dxy2)
    return start


def belt_layout(s: MujocoSettings) -> RodLayout:
    H, v, T, dl, r0 = s.height, s.feed_speed, s.duration, s.dl, s.radius
    n_free = int(math.floor((H - 2.0 * r0) / dl))          # edges below the nozzle at t = 0
    n_held = int(math.ceil(v * T / dl)) + s.held_constrained + 1
    n_nodes = n_free + n_held + 1
    top = np.array([0.0, 0.0, H + n_held * dl])
    line = np.zeros((n_nodes, 3))
    line[:, 2] = top[2] - dl * np.arange(n_nodes)[::-1]
    start = line.copy()
    start[: n_free + 1] = perturbed_free_rod(line[: n_free + 1], dl, s.perturbation, s.seed)
    kappa = s.kappa_n
    if kappa > 0:
        rest = arc_points(n_nodes, dl, kappa) + np.array([0.0, 0.0, line[0, 2]])
    else:
        rest = line
    return RodLayout(rest_points=rest, start_points=start, dl=dl, i_nozzle=n_free, kappa=kappa)


def cantilever_layout(s: MujocoSettings) -> RodLayout:
    L, dl = s.length, s.dl
    n_edges = int(round(L / dl))
    dl = L / n_edges
    pts = np.zeros((n_edges + 1, 3))
    pts[:, 0] = dl * np.arange(n_edges + 1)
    pts[:, 2] = CANTILEVER_HEIGHT
    kappa = s.kappa_n
    rest = pts.copy()
    if kappa > 0:  # curved at rest in the vertical plane, bending downwards, clamped tangent +x
        a = arc_points(n_edges + 1, dl, kappa)   # rotate: tangent +z -> +x, curvature +x -> -z (downwards)
        rest = np.stack([a[:, 2], np.zeros(len(a)), CANTILEVER_HEIGHT - a[:, 0]], axis=1)
    return RodLayout(rest_points=rest, start_points=pts, dl=dl, i_nozzle=-1)


def _rod_common(fc: ET.Element, s: MujocoSettings, layout: RodLayout) -> None:
    mass = s.density * math.pi * s.radius ** 2 * layout.dl * layout.n_nodes
    fc.set("radius", _fmt(s.radius))
    fc.set("mass", _fmt(mass))
    fc.set("point", _vec(layout.rest_points))
    edge = fc.find("edge")
    edge.set("equality", "true")
    edge.set("solref", f"{_fmt(-s.edge_stiffness)} {_fmt(-s.edge_damping)}")
    el = fc.find("elasticity")
    el.set("young", _fmt(s.young))
    el.set("poisson", "0")                       # MuJoCo needs nu < 0.5: give G directly
    shear = s.shear_modulus if s.twist else s.shear_modulus * 1e-6     # (twist off: nearly free torsion)
    el.set("shear", _fmt(shear))
    el.set("damping", _fmt(s.retardation_time))   # Kelvin-Voigt retardation time [s] (rod.retardation_time)


def _option(root: ET.Element, s: MujocoSettings) -> None:
    opt = root.find("option")
    opt.set("timestep", _fmt(s.timestep))
    opt.set("integrator", "discrete")
    opt.set("solver", "Newton" if s.solver == "auto" else s.solver)
    opt.set("cone", s.cone)
    opt.set("impratio", _fmt(s.impratio))
    opt.set("gravity", f"0 0 {_fmt(-s.gravity)}")


#: Vertices of a model's first edge held on the belt by the sink (a model that starts behind removed rod).
SINK_VERTICES = 2


def contact_solref(s: MujocoSettings) -> str:
    """The rod-belt contact's solref text: (contact_timeconst [s], contact_dampratio)."""
    return f"{_fmt(s.contact_timeconst)} {_fmt(s.contact_dampratio)}"


def _belt_template(s):
    """The belt template with the settings' options, the belt's surface velocity and friction: (root, worldbody,
    belt geom, friction text).

    The belt geom carries the rod contact's solref and solimp too. MuJoCo combines the two geoms' parameters of a
    contact (option solmix, 'average' by default; both modes reproduce two identical geoms' own): left at the
    plane's defaults (0.02 1; 0.9 0.95 0.001) the contact run would be their mix with the settings' (time
    constant (contact_timeconst + 0.02) / 2, impedance 0.945), and a lying rod would sink 0.09 mm instead of
    g tc^2 (1 - d) / d = 3.3 micron at dt = 2.9 ms (docs/results/mujoco_heel_convergence.md)."""
    root = _load_template("belt")
    _option(root, s)
    wb = root.find("worldbody")
    fric = f"{_fmt(s.friction)} {_fmt(s.torsional_friction)} {_fmt(s.rolling_friction)}"
    belt = wb.find("geom[@name='belt']")
    belt.set("surfacevel", f"{_fmt(s.belt_speed)} 0 0 0 0 0")
    belt.set("friction", fric)
    belt.set("solref", contact_solref(s))
    belt.set("solimp", CONTACT_SOLIMP)
    return root, wb, belt, fric


def belt_model_xml(s: MujocoSettings, layout: RodLayout | None = None, *, sink: bool = False
                   ) -> tuple[str, RodLayout]:
    """The belt scene's MJCF text and rod layout (nozzle equalities are added at run time as data): the whole
    rod of :func:`belt_layout`, or ``layout`` (a window of it, :meth:`RodLayout.window`).

    sink: add a body 'sink' on a slide joint 'sink_x' along x (driven at the belt speed at run time) holding the
    rod's first edge: ``connect`` equalities 'sink_0', 'sink_1' on vertices 0 and 1 and a joint equality
    'sink_twist' on the first edge's twist, with the nozzle clamp's stiffness (a clamp moving with the belt)."""
    layout = layout or belt_layout(s)
    root, wb, belt, fric = _belt_template(s)
    vmax = max([s.belt_speed] + [v for _, v in s.belt_schedule])
    half = max(2.0, 1.5 * (vmax * s.duration + s.height))
    belt.set("size", f"{_fmt(half)} {_fmt(half)} 0.01")
    wb.find("site[@name='nozzle']").set("pos", f"0 0 {_fmt(s.height)}")
    cam = wb.find("camera[@name='top']")
    cam.set("pos", f"0 0 {_fmt(max(1.0, 3.0 * s.height))}")
    fc = wb.find("flexcomp")
    _rod_common(fc, s, layout)
    c = fc.find("contact")
    c.set("condim", "6")
    c.set("friction", fric)
    c.set("solref", contact_solref(s))
    c.set("solimp", CONTACT_SOLIMP)
    # connect equalities for the held vertices nearest the nozzle, and twist-joint equalities for the
    # held edges (re-pointed at run time as the clamp moves up); all with the edges' stiffness
    eq = root.find("equality")
    if eq is None:
        eq = ET.SubElement(root, "equality")
    hold = {"solref": f"{_fmt(-s.edge_stiffness)} {_fmt(-s.edge_damping)}", "solimp": "0.99 0.999 0.0001"}
    n_eq = s.held_constrained
    for k in range(n_eq):
        ET.SubElement(eq, "connect", name=f"hold_{k}", body1=f"rod_{layout.i_nozzle + k}", body2="feeder",
                      anchor="0 0 0", **hold)
    # twist hinges of the edges from the one crossing the nozzle to the top of the window: edge e joins
    # vertices e and e+1; the joint targets are re-pointed at run time as the window moves up
    for k in range(n_eq + 1):
        e = layout.i_nozzle - 1 + k
        ET.SubElement(eq, "joint", name=f"twist_hold_{k}", joint1=f"rod_twist_{e}", polycoef="0 0 0 0 0", **hold)
    if sink:
        body = ET.SubElement(wb, "body", name="sink", pos="0 0 0", gravcomp="1")
        ET.SubElement(body, "joint", name="sink_x", type="slide", axis="1 0 0")
        ET.SubElement(body, "geom", name="sink", type="sphere", size="0.002", mass="1", contype="0",
                      conaffinity="0", rgba="0.3 1 0.3 1")
        for k in range(SINK_VERTICES):
            ET.SubElement(eq, "connect", name=f"sink_{k}", body1=f"rod_{k}", body2="sink", anchor="0 0 0", **hold)
        ET.SubElement(eq, "joint", name="sink_twist", joint1="rod_twist_0", polycoef="0 0 0 0 0", **hold)
    return _tostring(root), layout


def cantilever_model_xml(s: MujocoSettings) -> tuple[str, RodLayout]:
    layout = cantilever_layout(s)
    root = _load_template("cantilever")
    _option(root, s)
    fc = root.find("worldbody").find("flexcomp")
    _rod_common(fc, s, layout)
    return _tostring(root), layout


def lying_rod_xml(s: MujocoSettings, *, direction: str, length: float) -> str:
    """The belt scene's belt and rod settings, with a straight rod of ``length`` [m] lying on the belt along
    ``direction`` ('x', along the belt velocity, or 'y', across it) and no nozzle: used to test the belt."""
    if direction not in ("x", "y"):
        raise ValueError(f"direction: must be 'x' or 'y', got {direction!r}")
    dl = s.dl
    n = int(round(length / dl)) + 1
    pts = np.zeros((n, 3))
    pts[:, 0 if direction == "x" else 1] = dl * np.arange(n) - 0.5 * dl * (n - 1)
    pts[:, 2] = s.radius
    layout = RodLayout(rest_points=pts, start_points=pts, dl=dl, i_nozzle=-1)
    root, wb, _, fric = _belt_template(s)
    fc = wb.find("flexcomp")
    _rod_common(fc, s, layout)
    c = fc.find("contact")
    c.set("friction", fric)
    c.set("solref", contact_solref(s))
    c.set("solimp", CONTACT_SOLIMP)
    return _tostring(root)


def flex_rod_xml(points: np.ndarray, *, radius: float, mass: float, young: float, shear: float, timestep: float,
                 edge_stiffness: float, gravity: float = 0.0, damping: float = 0.0, pin=(), equality: str = "",
                 name: str = "free-rod", digits: int = 9) -> str:
    """A standalone MJCF of one 1D flexcomp rod without contacts: rest shape ``points`` (n_nodes, 3) [m], total
    ``mass`` [kg] spread over the vertices, elasticity ``young`` and ``shear`` [Pa] (bending and twist of the
    rod of ``radius`` [m]), edge lengths held by equality constraints of stiffness ``edge_stiffness`` [1/s^2]
    (solref -k -2 sqrt(k): critically damped), vertices ``pin`` (indices) fixed, ``equality`` extra
    <equality> children (MJCF text), ``gravity`` [m/s^2] along -z, the discrete integrator and Newton solver,
    numbers written with ``digits`` significant digits."""
    f = (lambda x: f"{x:.{digits}g}")
    k = edge_stiffness
    pts = " ".join(f(float(v)) for v in np.ravel(np.asarray(points, dtype=float)))
    pin_xml = f'\n      <pin id="{" ".join(str(int(i)) for i in pin)}"/>' if len(pin) else ""
    eq_xml = f"\n  <equality>\n{equality}\n  </equality>" if equality else ""
    return f"""<mujoco model="{name}">
  <option timestep="{f(timestep)}" integrator="discrete" solver="Newton" gravity="0 0 {f(0.0 - gravity)}"/>
  <worldbody>
    <flexcomp name="rod" type="direct" dim="1" radius="{f(radius)}" mass="{f(mass)}"
              point="{pts}">
      <contact contype="0" conaffinity="0" selfcollide="none"/>
      <edge equality="true" solref="{f(-k)} {f(-2 * math.sqrt(k))}" solimp="0.99 0.999 0.0001"/>
      <elasticity young="{f(young)}" poisson="0" shear="{f(shear)}" damping="{f(damping)}"/>{pin_xml}
    </flexcomp>
  </worldbody>{eq_xml}
</mujoco>
"""


def free_rod_xml(points: np.ndarray, *, radius: float, density: float, young: float, poisson: float,
                 timestep: float, gravity: float = 0.0, damping: float = 0.0, max_stretch: float = 1e-3) -> str:
    """A free rod with rest shape ``points`` (n_nodes, 3) [m] of a material (``density`` [kg/m^3], ``young``
    [Pa], ``poisson``), its edges stiff enough that the rod's weight stretches one by ``max_stretch``: used by
    tests of rest curvature."""
    pts = np.asarray(points, dtype=float)
    dl = float(np.mean(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    return flex_rod_xml(pts, radius=radius, mass=density * math.pi * radius ** 2 * dl * len(pts), young=young,
                        shear=young / (2 * (1 + poisson)), timestep=timestep, gravity=gravity, damping=damping,
                        edge_stiffness=9.81 * dl * len(pts) / (max_stretch * dl ** 2))


def _tostring(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def model_xml(s: MujocoSettings) -> tuple[str, RodLayout]:
    """The MJCF text and rod layout of a resolved belt or cantilever scene."""
    if s.kind == "belt":
        return belt_model_xml(s)
    if s.kind == "cantilever":
        return cantilever_model_xml(s)
    from ..schema import ConfigError
    raise ConfigError(f"scene.kind: the MuJoCo backend generates 'belt' and 'cantilever' scenes, got {s.kind!r}")


def write_model(xml_text: str, path) -> Path:
    """Write MJCF text to ``path`` atomically (parents created); returns the path."""
    from ..paths import write_text
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text(path, xml_text)


def keep_run_model(result, out_dir) -> None:
    """Move the MJCF text a run generated (``result.extra["model_xml"]``) into ``out_dir/model.xml`` (when
    out_dir is given), listed as the result's file 'model'."""
    xml = result.extra.pop("model_xml", None)
    if out_dir is not None and xml is not None:
        result.files["model"] = str(write_model(xml, Path(out_dir) / "model.xml"))
