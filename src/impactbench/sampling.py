"""Sampled impacts: each scenario family's parameter space, drawn by a seeded
low-discrepancy design and turned into scenes.

A family (the ``[family]`` table of its ``scenarios/<family>.toml``) declares
its ``builder``, the regimes it means to exercise and one or more
``[[family.region]]`` tables: a share of the samples, the ranges of the
builder's parameters there (and a region's own ``builder`` if it differs).
A parameter is a constant (a number), a uniform range ``[low, high]``, a
log-uniform one ``{low = .., high = .., scale = "log"}`` or a choice
``{values = [..]}``: sizes and masses are drawn from a few values, so that
engines can reuse a world built for one sample in the next. Each region's points come from a scrambled Halton design
(:mod:`impactbench.halton`, the points of ``scipy.stats.qmc.Halton``) seeded from (family, region, seed): the samples
are a function of (family, seed, n) alone, and the first points do not
depend on n.

Builders (the geometry is code, the ranges are data):

- ``ground``: one body (``shape`` = disk, sphere, rod or box) touching the
  ground at the origin; parameters ``radius`` | ``length``, ``thickness`` |
  ``width``, ``height`` (m), ``angle`` (rad: the rod's angle above the
  ground, the box's tilt; its lowest corner or end touches), ``mass`` (kg,
  default 1), the contact point's velocity as ``slip`` (m/s along +x) and
  ``normal_speed`` (m/s towards the ground) or as ``speed`` (m/s) and
  ``incidence`` (rad from the normal), ``spin`` (rad/s), ``mu`` or
  ``mu_ratio`` (mu as a multiple of the stick value |c|/a, eq. 13), ``e``.
- ``pair``: two free bodies, ``shape1`` (disk or rod, above) striking
  ``shape2`` (disk, or a level rod struck at ``offset`` x its length from its
  cg); parameters as ``ground`` per body with suffixes 1 and 2, plus
  ``mass_ratio`` (m1 / m2, m2 = 1 kg) and ``tilt`` (rad: the whole scene
  turned, so the normal is not vertical).

A family with ``dimension = 3`` samples 3-D scenes with the builders of
:mod:`impactbench.sampling3d` (classified by the spatial solver); its
``[[family.probe]]`` tables (a ``name``, the builder's ``parameters`` as
constants, ``options``) are the scenes of the rotation probe.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from .halton import scrambled_halton
from .routh import impact_constants
from .scene import Box, Disk, Ground, Rod, Scene, SceneBody, analytic, contact, validate_scene

__all__ = [
    "BUILDERS",
    "Family",
    "Parameter",
    "Region",
    "Sample",
    "classify",
    "family_from_dict",
    "probe_samples",
    "sample_family",
]


@dataclass(frozen=True, slots=True)
class Parameter:
    """One parameter of a region: a constant, a uniform / log-uniform range, or a choice of values."""

    name: str
    low: float
    high: float
    scale: str = "linear"
    """``linear`` or ``log``; ``low == high`` is a constant."""
    values: tuple[float, ...] = ()
    """When given, the parameter takes one of these (each with the same share); low, high are their bounds."""

    def __post_init__(self) -> None:
        if self.scale not in ("linear", "log"):
            raise ValueError(f"parameter {self.name}: scale must be linear or log, got {self.scale!r}")
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low > self.high:
            raise ValueError(f"parameter {self.name}: need finite low <= high, got [{self.low}, {self.high}]")
        if self.scale == "log" and self.low <= 0:
            raise ValueError(f"parameter {self.name}: a log range needs low > 0, got {self.low}")

    @property
    def constant(self) -> bool:
        """Whether the parameter takes one value."""
        return self.low == self.high

    def value(self, unit: float) -> float:
        """The parameter at ``unit`` in [0, 1) of its range."""
        if self.values:
            return self.values[min(int(unit * len(self.values)), len(self.values) - 1)]
        if self.scale == "log":
            return float(math.exp(math.log(self.low) + unit * (math.log(self.high) - math.log(self.low))))
        return float(self.low + unit * (self.high - self.low))


@dataclass(frozen=True, slots=True)
class Region:
    """A part of a family's parameter space and its share of the samples."""

    name: str
    share: float
    parameters: tuple[Parameter, ...]
    builder: str
    """The :data:`BUILDERS` entry that turns a parameter set into a scene."""
    options: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    """The builder's non-numeric choices, e.g. ``shape = "rod"``."""


@dataclass(frozen=True, slots=True)
class Family:
    """A scenario family's sampled space."""

    name: str
    regimes: tuple[str, ...]
    """The regimes the family is meant to exercise."""
    regions: tuple[Region, ...]
    tags: tuple[str, ...] = ()
    dimension: int = 2
    """2: planar scenes (:data:`BUILDERS`); 3: 3-D scenes (:data:`impactbench.sampling3d.BUILDERS3D`)."""
    probes: tuple[Region, ...] = ()
    """Named scenes of the rotation probe: each a region of constant parameters (3-D families)."""


@dataclass(frozen=True, slots=True)
class Sample:
    """One sampled impact: where it came from and its scene."""

    family: str
    index: int
    """Position in the family's design for (seed, n)."""
    region: str
    params: Mapping[str, float]
    scene: Scene
    regime: str
    """Routh-Poisson regime of the scene's impact."""
    diagram: str
    """The seed's Fig. 4 type of that solution."""
    model_regime: str
    """Regime of the newton-lcp one-step impulse (the engines' model, one friction coefficient)."""

    @property
    def dimension(self) -> int:
        return 2

    @property
    def tier(self) -> int | None:
        """The 3-D solver's tier; None for a planar sample."""
        return None


def classify(family: str, index: int, region: str, params: Mapping[str, float], scene: Scene) -> Sample:
    """The sample of ``scene``, classified by Routh (Poisson) and by the newton-lcp model."""
    truth = analytic(scene).outcome
    model = analytic(replace(scene, mu_static=None), law="newton-lcp").outcome
    return Sample(
        family, index, region, MappingProxyType(dict(params)), scene, truth.regime, truth.diagram, model.regime
    )


def _parameter(name: str, spec: Any, where: str) -> Parameter:
    if isinstance(spec, bool):
        raise ValueError(f"{where}.{name}: a number, [low, high] or {{low, high, scale}}, got {spec!r}")
    if isinstance(spec, int | float):
        return Parameter(name, float(spec), float(spec))
    if isinstance(spec, list) and len(spec) == 2:
        return Parameter(name, float(spec[0]), float(spec[1]))
    if isinstance(spec, Mapping) and {"low", "high"} <= set(spec) <= {"low", "high", "scale"}:
        return Parameter(name, float(spec["low"]), float(spec["high"]), str(spec.get("scale", "linear")))
    if isinstance(spec, Mapping) and set(spec) == {"values"} and isinstance(spec["values"], list) and spec["values"]:
        values = tuple(float(v) for v in spec["values"])
        return Parameter(name, min(values), max(values), values=values)
    raise ValueError(f"{where}.{name}: a number, [low, high], {{low, high, scale}} or {{values}}, got {spec!r}")


def _builders(dimension: int) -> Mapping[str, Any]:
    if dimension == 3:
        from .sampling3d import BUILDERS3D

        return BUILDERS3D
    return BUILDERS


def _region(table: Mapping[str, Any], where: str, builder: Any, builders: Mapping[str, Any], i: int) -> Region:
    extra = set(table) - {"name", "share", "parameters", "options", "builder"}
    if extra:
        raise ValueError(f"{where}: unknown key {sorted(extra)[0]!r}")
    region_builder = table.get("builder", builder)
    if region_builder not in builders:
        raise ValueError(f"{where}.builder must be one of {', '.join(builders)}; got {region_builder!r}")
    params = tuple(_parameter(k, v, f"{where}.parameters") for k, v in table.get("parameters", {}).items())
    share = float(table.get("share", 1.0))
    if not share > 0:
        raise ValueError(f"{where}.share must be positive, got {share}")
    options = MappingProxyType({str(k): str(v) for k, v in table.get("options", {}).items()})
    return Region(str(table.get("name", f"region{i}")), share, params, str(region_builder), options)


def family_from_dict(name: str, data: Mapping[str, Any]) -> Family:
    """A :class:`Family` from its ``[family]`` table; ValueError naming the field."""
    unknown = set(data) - {"builder", "regimes", "region", "tags", "description", "dimension", "probe"}
    if unknown:
        raise ValueError(f"family: unknown key {sorted(unknown)[0]!r}")
    dimension = data.get("dimension", 2)
    if dimension not in (2, 3) or isinstance(dimension, bool):
        raise ValueError(f"family.dimension must be 2 or 3, got {dimension!r}")
    if "probe" in data and dimension != 3:
        raise ValueError("family.probe: probe scenes belong to a family with dimension = 3")
    builder, builders = data.get("builder"), _builders(dimension)
    regions = [
        _region(table, f"family.region[{i}]", builder, builders, i) for i, table in enumerate(data.get("region", ()))
    ]
    if not regions:
        raise ValueError("family: needs at least one [[family.region]]")
    probes = tuple(
        _region(table, f"family.probe[{i}]", builder, builders, i) for i, table in enumerate(data.get("probe", ()))
    )
    for i, probe in enumerate(probes):
        if "name" not in data["probe"][i] or not all(p.constant and not p.values for p in probe.parameters):
            raise ValueError(f"family.probe[{i}]: needs a name and constant parameters")
    return Family(name, tuple(data.get("regimes", ())), tuple(regions), tuple(data.get("tags", ())), dimension, probes)


def _counts(regions: Sequence[Region], n: int) -> list[int]:
    """Samples per region: ``n`` split by share, largest remainders first."""
    total = sum(r.share for r in regions)
    exact = [n * r.share / total for r in regions]
    counts = [math.floor(x) for x in exact]
    by_remainder = sorted(range(len(regions)), key=lambda i: (counts[i] - exact[i], i))
    for i in by_remainder[: n - sum(counts)]:
        counts[i] += 1
    return counts


def _design(family: str, region: Region, seed: int, n: int) -> list[dict[str, float]]:
    """``n`` parameter sets of ``region`` from its seeded scrambled Halton design."""
    varying = [p for p in region.parameters if not p.constant]
    rng = np.random.default_rng([seed, zlib.crc32(family.encode()), zlib.crc32(region.name.encode())])
    units = scrambled_halton(max(len(varying), 1), n, rng)
    rows = []
    for point in units:
        values = {p.name: p.low for p in region.parameters if p.constant}
        values.update({p.name: p.value(float(u)) for p, u in zip(varying, point)})
        rows.append(values)
    return rows


def _build(family: Family, region: Region, name: str, index: int, values: Mapping[str, float]) -> Any:
    """The classified sample of one parameter set (a :class:`Sample`, or a 3-D one)."""
    tags = (*family.tags, region.name)
    scene = _builders(family.dimension)[region.builder](name, tags, values, region.options)
    if family.dimension == 3:
        from .sampling3d import classify3d

        return classify3d(family.name, index, region.name, values, scene)
    return classify(family.name, index, region.name, values, scene)


def sample_family(family: Family, *, seed: int, n: int) -> tuple[Any, ...]:
    """The family's ``n`` samples for ``seed``, in design order (:class:`Sample` values, or
    :class:`~impactbench.sampling3d.Sample3D` for a 3-D family)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    samples: list[Any] = []
    for region, count in zip(family.regions, _counts(family.regions, n)):
        for values in _design(family.name, region, seed, count):
            index = len(samples)
            name = f"{family.name}/{seed}/{index}"
            try:
                samples.append(_build(family, region, name, index, values))
            except ValueError as error:
                raise ValueError(f"{name} (region {region.name}, {values}): {error}") from error
    return tuple(samples)


def probe_samples(family: Family) -> tuple[Any, ...]:
    """The family's named probe scenes as classified samples (index -1)."""
    out = []
    for probe in family.probes:
        values = {p.name: p.low for p in probe.parameters}
        try:
            out.append(_build(family, probe, f"{family.name}/{probe.name}", -1, values))
        except ValueError as error:
            raise ValueError(f"{family.name} probe {probe.name}: {error}") from error
    return tuple(out)


# ---------------------------------------------------------------------------
# Builders
# ---------------------------------------------------------------------------

Vec = tuple[float, float]


def _shape(kind: str, p: Mapping[str, float], suffix: str = "") -> Disk | Rod | Box:
    def get(key: str, default: float) -> float:
        return p.get(key + suffix, default)

    if kind in ("disk", "sphere"):
        return Disk(get("radius", 0.1), "sphere" if kind == "sphere" else "cylinder")
    if kind == "rod":
        return Rod(get("length", 1.0), get("thickness", 0.02))
    if kind == "box":
        return Box(get("width", 0.06), get("height", 0.06))
    raise ValueError(f"shape must be disk, sphere, rod or box; got {kind!r}")


def _touching_above(shape: Disk | Rod | Box, angle: float) -> tuple[Vec, float]:
    """The cg (m) and angle (rad) that put the shape's lowest point at the origin, above y = 0."""
    if isinstance(shape, Disk):
        return (0.0, shape.radius), 0.0
    if isinstance(shape, Rod):
        half, r = shape.length / 2.0, shape.thickness / 2.0
        return (half * math.cos(angle), half * math.sin(angle) + r), angle
    w, h = shape.width / 2.0, shape.height / 2.0
    # The corner at local (-w, -h) is lowest for an angle in (0, pi/2).
    corner = (-w * math.cos(angle) + h * math.sin(angle), -w * math.sin(angle) - h * math.cos(angle))
    return (-corner[0], -corner[1]), angle


def _contact_velocity(p: Mapping[str, float]) -> Vec:
    """The velocity (m/s) of body 1's contact point relative to body 2's: (slip, -normal speed)."""
    if "incidence" in p:
        speed, incidence = p["speed"], p["incidence"]
        return speed * math.sin(incidence), -speed * math.cos(incidence)
    return p.get("slip", 0.0), -p["normal_speed"]


def _cg_velocity(point_velocity: Vec, omega: float, cg: Vec, point: Vec) -> Vec:
    """The cg velocity giving ``point`` the velocity ``point_velocity`` (world, m/s)."""
    rx, ry = point[0] - cg[0], point[1] - cg[1]
    return point_velocity[0] + omega * ry, point_velocity[1] - omega * rx


def _material(name: str, tags: Sequence[str], bodies: tuple[SceneBody, SceneBody], p: Mapping[str, float]) -> Scene:
    """The scene, with ``mu`` set from ``mu_ratio`` x the stick value |c|/a when given."""
    scene = Scene(name, bodies, e=p["e"], mu=p.get("mu", 0.0), tags=tuple(tags))
    if "mu_ratio" in p:
        where = contact(scene)
        a, _, c, _ = impact_constants(where.body1, where.body2)
        scene = Scene(name, bodies, e=p["e"], mu=p["mu_ratio"] * abs(c) / a, tags=tuple(tags))
    return validate_scene(scene)


def build_ground(name: str, tags: Sequence[str], p: Mapping[str, float], options: Mapping[str, str]) -> Scene:
    """One body touching the ground at the origin (module docstring: ``ground``)."""
    shape = _shape(options.get("shape", "disk"), p)
    cg, angle = _touching_above(shape, p.get("angle", 0.0))
    omega = p.get("spin", 0.0)
    velocity = _cg_velocity(_contact_velocity(p), omega, cg, (0.0, 0.0))
    body = SceneBody(shape, mass=p.get("mass", 1.0), position=cg, angle=angle, velocity=velocity, omega=omega)
    return _material(name, tags, (body, SceneBody(Ground())), p)


def _below(shape: Disk | Rod | Box, offset: float) -> Vec:
    """The cg (m) that puts the shape's top at the origin: a disk's top point, a level rod's upper side."""
    if isinstance(shape, Disk):
        return (0.0, -shape.radius)
    if isinstance(shape, Rod):
        return (-offset * shape.length, -shape.thickness / 2.0)
    raise ValueError("the lower body of a pair must be a disk or a rod")


def _turned(v: Vec, tilt: float) -> Vec:
    c, s = math.cos(tilt), math.sin(tilt)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def build_pair(name: str, tags: Sequence[str], p: Mapping[str, float], options: Mapping[str, str]) -> Scene:
    """Two free bodies meeting at the origin (module docstring: ``pair``)."""
    shape1 = _shape(options.get("shape1", "disk"), p, "1")
    shape2 = _shape(options.get("shape2", "disk"), p, "2")
    cg1, angle1 = _touching_above(shape1, p.get("angle1", 0.0))
    cg2 = _below(shape2, p.get("offset", 0.0))
    omega1, omega2 = p.get("spin1", 0.0), p.get("spin2", 0.0)
    v2 = (0.0, 0.0)  # body 2's cg at rest; its contact point moves with omega2 x (contact - cg2)
    point2 = (omega2 * cg2[1], -omega2 * cg2[0])
    relative = _contact_velocity(p)
    v1 = _cg_velocity((point2[0] + relative[0], point2[1] + relative[1]), omega1, cg1, (0.0, 0.0))
    tilt = p.get("tilt", 0.0)
    mass1 = p.get("mass_ratio", 1.0)
    body1 = SceneBody(shape1, mass1, _turned(cg1, tilt), angle1 + tilt, _turned(v1, tilt), omega1)
    body2 = SceneBody(shape2, 1.0, _turned(cg2, tilt), tilt, _turned(v2, tilt), omega2)
    return _material(name, tags, (body1, body2), p)


BUILDERS: Mapping[str, Callable[[str, Sequence[str], Mapping[str, float], Mapping[str, str]], Scene]] = (
    MappingProxyType({"ground": build_ground, "pair": build_pair})
)
"""Builder name -> function (scene name, tags, parameters, options) -> Scene."""
