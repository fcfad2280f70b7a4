r"""Repair of defective link inertias on request (``repair_inertia=True``, ``--repair-inertia``).

Modelled on MuJoCo's compiler options: ``balanceinertia`` (a diagonal inertia violating
A + B >= C gets all three elements set to their mean), ``boundmass`` and ``boundinertia``
(lower bounds on every body's mass and diagonal inertia). Here each link with a defect (see
:mod:`arbitrary_time.urdf_validation`) is repaired alone, in its own inertial frame, with the
smallest change that makes it physically consistent. With the principal moments
:math:`\lambda_1 \le \lambda_2 \le \lambda_3` along the axes R of the tensor I (I = R diag(λ) Rᵀ):

1. negative mass (only on links that never move; elsewhere it is an error): mass and tensor
   set to zero, the link is massless;
2. zero mass with a non-zero tensor: the tensor is set to zero (a link without mass has no
   rotational inertia; MuJoCo's ``boundmass`` would invent a mass instead);
3. a principal moment below :math:`m r_{min}^2` (:data:`MIN_GYRATION_RADIUS`, a point mass, a
   thin rod, or a negative moment on a link that never moves) is raised to it, like
   ``boundinertia`` with a bound proportional to the link's mass;
4. then, if :math:`\lambda_1 + \lambda_2 < \lambda_3`, :math:`\lambda_1` is raised to
   :math:`\lambda_3 - \lambda_2`: the least change that satisfies all three triangle
   inequalities (``balanceinertia`` moves all three moments to their mean instead).

The principal axes and the centre of mass are kept. What is simulated is the repaired model, and
the run's metadata records every change, so a replay repeats it from the same file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .urdf_validation import LinkInertia, ValidationReport

MIN_GYRATION_RADIUS = 0.01
"""Smallest radius of gyration a repaired link keeps about any axis [m]: 1 cm."""


@dataclass(frozen=True)
class Repair:
    """One link's inertia before and after repair.

    Attributes:
        link: the link.
        line: the line of its ``<inertial>``.
        kind: the defect repaired (``Defect.kind``).
        mass_before, mass_after: [kg].
        moments_before, moments_after: principal moments, ascending [kg m^2].
        inertia_after: the repaired tensor in the link's inertial frame [kg m^2], row by row.
    """

    link: str
    line: int | None
    kind: str
    mass_before: float
    mass_after: float
    moments_before: tuple[float, float, float]
    moments_after: tuple[float, float, float]
    inertia_after: tuple[tuple[float, ...], ...]

    def to_dict(self) -> dict[str, object]:
        """A JSON-friendly dict."""
        return {"link": self.link, "line": self.line, "kind": self.kind,
                "mass_before": self.mass_before, "mass_after": self.mass_after,
                "moments_before": list(self.moments_before),
                "moments_after": list(self.moments_after),
                "inertia_after": [list(r) for r in self.inertia_after]}


def repaired_inertia(mass: float, inertia: np.ndarray) -> tuple[float, np.ndarray]:
    """The physically consistent (mass [kg], tensor [kg m^2]) replacing a defective pair."""
    if mass <= 0:
        return 0.0, np.zeros((3, 3))
    sym = 0.5 * (inertia + inertia.T)
    moments, axes = np.linalg.eigh(sym)
    moments = np.maximum(moments, mass * MIN_GYRATION_RADIUS**2)
    order = np.argsort(moments)
    moments, axes = moments[order], axes[:, order]
    if moments[0] + moments[1] < moments[2]:
        moments[0] = moments[2] - moments[1]
    fixed = axes @ np.diag(moments) @ axes.T
    return float(mass), 0.5 * (fixed + fixed.T)


def repair_defects(report: ValidationReport) -> tuple[Repair, ...]:
    """A repair for every link with a defect, in file order (one per link)."""
    repairs: dict[str, Repair] = {}
    for defect in report.defects:
        if defect.link in repairs:
            continue
        link: LinkInertia = report.links[defect.link]
        assert link.mass is not None and link.inertia is not None  # a defect needs both
        mass, tensor = repaired_inertia(link.mass, link.inertia)
        repairs[defect.link] = Repair(
            defect.link, defect.line, defect.kind, float(link.mass), mass,
            _moments(link.inertia), _moments(tensor),
            tuple(tuple(float(x) for x in row) for row in tensor))
    return tuple(repairs.values())


def format_repairs(repairs: tuple[Repair, ...] | list[Repair]) -> str:
    """A table of what changed, one row per link (masses [kg], principal moments [kg m^2])."""
    rows = [("link", "defect", "mass", "principal moments")]
    for r in repairs:
        mass = f"{r.mass_before:g}" if r.mass_before == r.mass_after else \
            f"{r.mass_before:g} -> {r.mass_after:g}"
        rows.append((r.link, r.kind, mass, f"{_show(r.moments_before)} -> "
                                           f"{_show(r.moments_after)}"))
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    return "\n".join(f"  {a:<{widths[0]}}  {b:<{widths[1]}}  {c:<{widths[2]}}  {d}"
                     for a, b, c, d in rows)


def _moments(tensor: np.ndarray) -> tuple[float, float, float]:
    values = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    return float(values[0]), float(values[1]), float(values[2])


def _show(moments: tuple[float, float, float]) -> str:
    return "(" + ", ".join(f"{m:.4g}" for m in moments) + ")"
