"""A scanning phantom: simple solids in image (CT) coordinates, each of one material; and scan plans.

The seed scanned plastic and rubber objects inside a phantom skull (§4.4). Here a phantom is YAML
(``conf/phantom/*.yaml``, millimetres): solids (``sphere`` with ``radius_mm``; ``box`` with
``size_mm`` [x, y, z]; ``cylinder`` along z with ``radius_mm`` and ``height_mm``), each centred at
``center_mm`` and made of a ``material`` — a class label of the spectral library the emulated
spectrometer serves — plus the ``fiducials_mm`` touched for registration. A scan plan is a ``grid``
(``center_mm``, ``size_mm`` [x, y], ``spacing_mm``; a plane at the centre's z) or listed ``targets_mm``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

Shape = Literal["sphere", "box", "cylinder"]


@dataclass(frozen=True)
class Solid:
    """One object of the phantom (image coordinates, mm)."""

    name: str
    shape: Shape
    center_mm: tuple[float, float, float]
    material: str
    radius_mm: float = 0.0
    size_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    height_mm: float = 0.0

    def __post_init__(self) -> None:
        if self.shape not in ("sphere", "box", "cylinder"):
            raise ValueError(f"solid {self.name!r}: unknown shape {self.shape!r}; expected sphere, box or cylinder")
        needs = {"sphere": self.radius_mm > 0, "box": min(self.size_mm) > 0, "cylinder": self.radius_mm > 0}
        if not needs[self.shape] or (self.shape == "cylinder" and self.height_mm <= 0):
            raise ValueError(f"solid {self.name!r}: a {self.shape} needs positive dimensions")

    def signed_distance_mm(self, points: np.ndarray) -> np.ndarray:
        """Distance outside the surface (negative inside), per point ``(n, 3)``."""
        rel = np.atleast_2d(points) - np.asarray(self.center_mm)
        if self.shape == "sphere":
            return np.linalg.norm(rel, axis=1) - self.radius_mm
        if self.shape == "box":
            q = np.abs(rel) - np.asarray(self.size_mm) / 2
            return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
        radial = np.linalg.norm(rel[:, :2], axis=1) - self.radius_mm
        axial = np.abs(rel[:, 2]) - self.height_mm / 2
        q = np.stack([radial, axial], axis=1)
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)

    def surface_points(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points on the surface (for drawing the model in an AR view)."""
        c = np.asarray(self.center_mm)
        if self.shape == "sphere":
            v = rng.normal(size=(n, 3))
            return c + self.radius_mm * v / np.linalg.norm(v, axis=1, keepdims=True)
        if self.shape == "box":
            p = rng.uniform(-0.5, 0.5, (n, 3)) * np.asarray(self.size_mm)
            axis = rng.integers(0, 3, n)
            p[np.arange(n), axis] = np.sign(rng.uniform(-1, 1, n)) * np.asarray(self.size_mm)[axis] / 2
            return c + p
        angle = rng.uniform(0, 2 * np.pi, n)
        z = rng.uniform(-self.height_mm / 2, self.height_mm / 2, n)
        return c + np.stack([self.radius_mm * np.cos(angle), self.radius_mm * np.sin(angle), z], axis=1)


class Phantom:
    """Solids and fiducials in image coordinates (mm)."""

    def __init__(self, solids: Sequence[Solid], fiducials_mm: np.ndarray, name: str = "phantom") -> None:
        self.solids = list(solids)
        self.fiducials_mm = np.asarray(fiducials_mm, dtype=float).reshape(-1, 3)
        self.name = name
        if len(self.fiducials_mm) < 3:
            raise ValueError(f"phantom {name!r}: at least 3 fiducials are needed for registration")

    @classmethod
    def from_node(cls, node: Mapping[str, Any]) -> Phantom:
        solids = []
        for i, raw in enumerate(node.get("objects", [])):
            item = dict(raw)
            try:
                solids.append(
                    Solid(
                        name=str(item.pop("name", f"object{i + 1}")),
                        shape=item.pop("shape"),
                        center_mm=tuple(float(v) for v in item.pop("center_mm")),  # type: ignore[arg-type]
                        material=str(item.pop("material")),
                        radius_mm=float(item.pop("radius_mm", 0.0)),
                        size_mm=tuple(float(v) for v in item.pop("size_mm", (0, 0, 0))),  # type: ignore[arg-type]
                        height_mm=float(item.pop("height_mm", 0.0)),
                    )
                )
            except KeyError as exc:
                raise ValueError(f"phantom.objects[{i}]: missing {exc.args[0]!r}") from None
            if item:
                raise ValueError(f"phantom.objects[{i}]: unknown keys {sorted(item)}")
        return cls(solids, np.asarray(node.get("fiducials_mm", []), dtype=float), str(node.get("name", "phantom")))

    @property
    def materials(self) -> list[str]:
        return sorted({s.material for s in self.solids})

    def material_at(self, points: np.ndarray, tolerance_mm: float = 0.5) -> np.ndarray:
        """Material of the first solid each point is inside or on (within ``tolerance_mm``); '' for none."""
        points = np.atleast_2d(points)
        out = np.full(len(points), "", dtype=object)
        for solid in reversed(self.solids):
            out[solid.signed_distance_mm(points) <= tolerance_mm] = solid.material
        return out.astype(str)


def plan_targets(node: Mapping[str, Any]) -> np.ndarray:
    """Scan targets ``(n, 3)`` in image coordinates (mm) from a plan node (see module docstring)."""
    kind = node.get("kind")
    if kind == "targets":
        targets = np.asarray(node.get("targets_mm", []), dtype=float).reshape(-1, 3)
    elif kind == "grid":
        center = np.asarray(node["center_mm"], dtype=float)
        sx, sy = (float(v) for v in node["size_mm"])
        step = float(node["spacing_mm"])
        if step <= 0:
            raise ValueError(f"plan.spacing_mm must be > 0, got {step}")
        xs = center[0] + np.arange(-sx / 2, sx / 2 + 1e-9, step)
        ys = center[1] + np.arange(-sy / 2, sy / 2 + 1e-9, step)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        targets = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, center[2])], axis=1)
    else:
        raise ValueError(f"plan.kind: {kind!r} is not a scan plan; expected 'grid' or 'targets'")
    if not len(targets):
        raise ValueError("the scan plan has no targets")
    return targets
