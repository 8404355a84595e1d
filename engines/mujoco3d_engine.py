"""MuJoCo replay of a 3-D impact: each free body on a free joint.

Frames: MuJoCo's world is the scene's (z up); the ground is a plane at z = 0 in
the world body. A free joint's qpos is the cg position and the quaternion
[w, x, y, z] (the scene's convention); its qvel is the cg velocity in world
axes and the angular velocity in *body* axes, rotated to and from the
scene's world vectors here; the end orientation is the qpos quaternion. Capsules and cylinders lie along the body's local
x axis (``fromto``), boxes take half sizes. The inertia is the scene's
principal moments about the body axes (``diaginertia``). Contacts come from
one explicit ``<contact><pair>`` (condim 3, friction mu along both tangents).

Settings are the planar MuJoCo adapter's (schema, recipes and presets,
``engines/mujoco_engine.py``), plus two cone variants: ``default-elliptic``
(MuJoCo's defaults with the elliptic cone) and ``accurate-pyramidal`` (the
accurate recipe with the pyramidal cone). The pyramidal cone's edges lie
along the contact frame's tangent axes, so its friction depends on the
direction of slip; the elliptic cone's does not.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import mujoco
import numpy as np

from impactbench import scene3d as s3
from impactbench.engine3d import Spatial, Trace3D, with_variants
from impactbench.engine_api import SEPARATED_STEPS, EngineError, Settings

from .mujoco_engine import _VERSION, GROUND_HALF, SCHEMA, MujocoEngine, _Options, _options, mjcf_head

__all__ = ["Mujoco3DEngine", "mjcf3d"]

_DIVERGED = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS)


def _fmt(values: Any) -> str:
    return " ".join(repr(float(v)) for v in values)


def _geom(shape: s3.Shape3D, name: str) -> str:
    """MJCF geom of a 3-D shape in its body's frame."""
    if isinstance(shape, s3.Sphere):
        return f'<geom name="{name}" type="sphere" size="{shape.radius!r}"/>'
    if isinstance(shape, s3.Box):
        return f'<geom name="{name}" type="box" size="{_fmt(0.5 * np.asarray(shape.size))}"/>'
    h = 0.5 * shape.length  # type: ignore[union-attr]
    kind = "capsule" if isinstance(shape, s3.Capsule) else "cylinder"
    return f'<geom name="{name}" type="{kind}" size="{shape.radius!r}" fromto="{-h!r} 0 0 {h!r} 0 0"/>'  # type: ignore[union-attr]


def mjcf3d(scene: s3.Scene3D, settings: Settings, o: _Options) -> str:
    """The MJCF model: the two geoms, free joints and one contact pair."""
    where = s3.contact(scene)
    parts = mjcf_head("impactbench-3d", scene.gravity, settings, o)
    for index, body in enumerate(scene.bodies):
        if body.is_ground:
            parts.append(f'<geom name="g{index}" type="plane" size="{GROUND_HALF!r} {GROUND_HALF!r} 1"/>')
            continue
        parts += [
            f'<body name="b{index}">',
            f'<inertial pos="0 0 0" mass="{body.mass!r}" diaginertia="{_fmt(s3.principal_inertia(body))}"/>',
            f'<freejoint name="j{index}"/>',
            _geom(body.shape, f"g{index}"),
            "</body>",
        ]
    parts.append("</worldbody>")
    pair = (
        f'<pair geom1="g{where.index2}" geom2="g{where.index1}" condim="3"'
        f' friction="{_fmt((scene.mu, scene.mu, 0.0, 0.0, 0.0))}"'
        f' solref="{_fmt(o.solref)}" solimp="{_fmt(o.solimp)}" margin="{o.margin!r}"'
    )
    if o.solreffriction is not None:
        pair += f' solreffriction="{_fmt(o.solreffriction)}"'
    parts += ["<contact>", pair + "/>", "</contact>", "</mujoco>"]
    return "\n".join(parts)


@dataclass(slots=True)
class _World:
    model: mujoco.MjModel
    data: mujoco.MjData
    qadr: dict[int, int]
    """Scene body index -> first qpos address (position, quaternion)."""
    vadr: dict[int, int]
    """Scene body index -> first qvel address (velocity, body-axes spin)."""


def _state(data: mujoco.MjData, qa: int, va: int) -> s3.State3D:
    """A free body's world velocity and spin from its qpos / qvel."""
    rotation = s3.rotation_matrix(data.qpos[qa + 3 : qa + 7])
    v = data.qvel[va : va + 3]
    w = rotation @ data.qvel[va + 3 : va + 6]
    return s3.State3D((float(v[0]), float(v[1]), float(v[2])), (float(w[0]), float(w[1]), float(w[2])))


def _unit(quaternion: Any) -> s3.Quaternion:
    """A free joint's qpos quaternion [w, x, y, z] (the scene's convention), normalised."""
    w, x, y, z = (float(c) for c in quaternion)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / norm, x / norm, y / norm, z / norm)


def _pose(world: _World, scene: s3.Scene3D) -> None:
    """Each free body's qpos (cg, quaternion) and qvel (world velocity, body-axes spin)."""
    for index, qa in world.qadr.items():
        body, va = scene.bodies[index], world.vadr[index]
        rotation = s3.rotation_matrix(body.orientation)
        world.data.qpos[qa : qa + 7] = (*body.position, *body.orientation)
        world.data.qvel[va : va + 6] = (*body.velocity, *(rotation.T @ np.asarray(body.omega)))


class Mujoco3DEngine(Spatial):
    """Replays a Scene3D in MuJoCo with free joints (pyramidal or elliptic cone)."""

    name = "mujoco"
    PARAMS = SCHEMA

    @property
    def version(self) -> str:
        return _VERSION

    def presets(self) -> Mapping[str, Settings]:
        """The planar adapter's presets plus ``default-elliptic`` and ``accurate-pyramidal``."""
        return with_variants(
            MujocoEngine().presets(),
            [
                ("default", "default-elliptic", {"cone": "elliptic"}),
                ("accurate", "accurate-pyramidal", {"cone": "pyramidal"}),
            ],
        )

    def build(self, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> _World:
        """Compile the model, pose the bodies and set their velocities (the model depends
        on the default :meth:`~impactbench.engine3d.Spatial.family` alone)."""
        o = _options(cast(Any, scene), settings, params)  # reads only scene.e
        model = mujoco.MjModel.from_xml_string(mjcf3d(scene, settings, o))
        if o.invweight_scale != 1.0:
            model.body_invweight0[1:] *= o.invweight_scale
        qadr, vadr = {}, {}
        for index, body in enumerate(scene.bodies):
            if not body.is_ground:
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"j{index}")
                qadr[index], vadr[index] = int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])
        world = _World(model, mujoco.MjData(model), qadr, vadr)
        _pose(world, scene)
        return world

    def reset(self, world: _World, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> None:
        """``mj_resetData`` (time, warm start and warnings as in a fresh MjData), then the poses."""
        mujoco.mj_resetData(world.model, world.data)
        _pose(world, scene)

    def run(self, world: _World, scene: s3.Scene3D, settings: Settings, params: Mapping[str, Any]) -> Trace3D:
        """Step until the contact has been quiet for SEPARATED_STEPS steps after
        carrying impulse; the impulse is body 1's momentum change minus gravity's."""
        model, data = world.model, world.data
        where = s3.contact(scene)
        i1 = where.index1
        va = world.vadr[i1]
        body1 = scene.bodies[i1]
        g_dv = np.array([0.0, 0.0, -scene.gravity * settings.dt])
        speed = max(max(math.sqrt(sum(c * c for c in b.velocity)) for b in scene.bodies), scene.gravity * settings.dt)
        quiet = 1e-12 * max(speed, 1e-12)
        impulse = np.zeros(3)
        penetration, contact_steps, last, step, separated = 0.0, 0, 0, 0, False
        t0 = time.perf_counter()
        for step in range(1, settings.max_steps + 1):
            before = data.qvel[va : va + 3].copy()
            mujoco.mj_step(model, data)
            dv = data.qvel[va : va + 3] - before - g_dv
            if data.ncon:
                penetration = max(penetration, -float(data.contact.dist[: data.ncon].min()))
            if data.ncon and float(np.abs(dv).max()) > quiet:
                impulse += body1.mass * dv
                contact_steps += 1
                last = step
            elif last and step - last >= SEPARATED_STEPS:
                separated = True
                break
        wall = time.perf_counter() - t0
        for warning in _DIVERGED:
            if data.warning[warning].number > 0:
                raise EngineError(f"MuJoCo diverged ({warning.name}) within {step} steps")
        states = [s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] * 2
        turns = [body.orientation for body in scene.bodies]
        for index, qa in world.qadr.items():
            states[index] = _state(data, qa, world.vadr[index])
            turns[index] = _unit(data.qpos[qa + 3 : qa + 7])
        return Trace3D(
            bodies=(states[0], states[1]),
            impulse=(float(impulse[0]), float(impulse[1]), float(impulse[2])),
            max_penetration=penetration,
            steps=step,
            contact_steps=contact_steps,
            separated=separated,
            wall_s=wall,
            orientations=(turns[0], turns[1]),
        )
