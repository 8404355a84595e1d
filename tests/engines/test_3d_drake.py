"""Drake's 3-D replays: floating bodies, the planar calibration reused, isotropic friction, the harness's rules."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from impactbench import scene3d as s3
from impactbench.compare3d import velocity_error3d
from impactbench.engine3d import spatial_engine
from impactbench.probe import probe
from impactbench.scene import Disk, Ground, Scene, SceneBody

from .scenes3d import (
    SPHERE_MASS,
    SPHERE_RADIUS,
    angular_momentum_about_contact,
    box_corner,
    sliding_sphere,
    tilted,
    two_spheres,
)

pytest.importorskip("pydrake")

PRESETS = ("default", "accurate", "accurate-sap", "accurate-lagged", "accurate-continuous")
INERTIA = 0.4 * SPHERE_MASS * SPHERE_RADIUS**2


@pytest.fixture(scope="module")
def drake3d():
    adapter = spatial_engine("drake")
    assert adapter is not None
    return adapter


def _closed_form(vx: float = 2.0) -> tuple[s3.State3D, s3.State3D]:
    """Tier 1 for sliding_sphere(vx) (tests/engines/scenes3d.py): P_n = 1.5 N s,
    friction 0.45 N s against the slip, spin 0.45 r / I about y."""
    return (
        s3.State3D((vx - 0.45 / SPHERE_MASS, 0.0, 0.5), (0.0, 0.45 * SPHERE_RADIUS / INERTIA, 0.0)),
        s3.State3D((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
    )


@pytest.mark.parametrize(
    ("preset", "tolerance"), [("accurate", 2e-4), ("accurate-lagged", 2e-4), ("accurate-continuous", 2e-4)]
)
def test_sliding_sphere_is_the_closed_form_to_the_compliance(drake3d, preset, tolerance):
    """The calibrated compliant contact (100 steps per contact) gives the closed form
    to 2e-4 C0 (measured 6.3e-5 TAMSI, 4.2e-5 lagged, 6.5e-5 continuous: mostly the
    contact's duration, the calibration stopping within 1e-6 of e)."""
    scene = sliding_sphere()
    replay = drake3d.replay3d(scene, preset)
    assert velocity_error3d(scene, replay.bodies, _closed_form()) < tolerance


def test_sap_changes_the_normal_impulse_while_sliding(drake3d):
    """SAP's normal impulse depends on the slip (its convex model's coupling of friction
    into the normal direction): calibrated frictionless to e, the sliding sphere gets
    1.4599 N s at 2 m/s and 1.5704 N s at 4 m/s (measured) where the closed form is
    1.5 at both; TAMSI stays within 1e-4 of it."""
    for vx, sap_normal in ((2.0, 1.4599), (4.0, 1.5704)):
        sap = drake3d.replay3d(sliding_sphere(vx=vx), "accurate-sap").impulse[2]
        tamsi = drake3d.replay3d(sliding_sphere(vx=vx), "accurate").impulse[2]
        assert sap == pytest.approx(sap_normal, abs=1e-4)
        assert abs(sap - 1.5) > 0.02
        assert tamsi == pytest.approx(1.5, rel=1e-4)


def test_friction_is_isotropic_for_every_solver(drake3d):
    """TAMSI's regularised Coulomb law and SAP's Lorentz cone do not depend on the slip
    direction: the probe's spread on the sliding sphere (4 m/s) is at rounding for the
    discrete solvers (measured <= 1.6e-15) and the continuous integrator's error
    control (1.2e-9); friction/normal is mu along the diagonal (to TAMSI's stiction
    regularisation and the lagged approximation: measured 0.2999988 and 0.3000091)."""
    labels = [f"drake:{p}" for p in PRESETS]
    result = probe(sliding_sphere(vx=4.0), labels)
    for label in labels:
        spread = result.engines[label].spread
        assert spread is not None and spread < (1e-8 if label.endswith("continuous") else 1e-13)
    diagonal = s3.rotated_about_normal(sliding_sphere(vx=4.0), math.radians(45.0))
    for preset in PRESETS:
        px, py, pn = drake3d.replay3d(diagonal, preset).impulse
        assert math.hypot(px, py) / pn == pytest.approx(0.3, rel=5e-5)


def test_the_calibration_is_the_planar_adapters(drake3d):
    """A sphere on the ground is the planar disk-as-sphere on the ground: the same
    effective normal mass (1/m) and C0, so the same calibrated (k, d, tau)."""
    from impactbench.engines.drake3d_engine import contact_law3d
    from impactbench.engines.drake_engine import contact_law

    planar = Scene(
        "disk",
        (
            SceneBody(
                Disk(SPHERE_RADIUS, "sphere"),
                SPHERE_MASS,
                (0.0, SPHERE_RADIUS),
                0.0,
                (2.0, -1.0),
                0.0,
                k=math.sqrt(0.4) * SPHERE_RADIUS,
            ),
            SceneBody(Ground()),
        ),
        e=0.5,
        mu=0.3,
    )
    for preset in ("accurate", "accurate-sap"):
        settings = drake3d.presets()[preset]
        law3d, notes3d = contact_law3d(sliding_sphere(), settings.dt, settings.params)
        law2d, notes2d = contact_law(planar, settings.dt, settings.params)
        assert law3d == pytest.approx(law2d, rel=1e-12)
        assert notes3d == notes2d


@pytest.mark.parametrize("preset", PRESETS)
def test_momentum_and_energy(drake3d, preset):
    """Two free spheres: linear momentum conserved to 1e-13 N s (measured <= 2.9e-15);
    the sliding sphere's angular momentum about the contact point to 1e-4 N m s
    (measured <= 1.9e-5: the contact lasts 100 steps while the sphere moves); no
    energy gain on the box corner."""
    spheres = two_spheres()
    replay = drake3d.replay3d(spheres, preset)
    change = sum(b.mass * np.subtract(s.velocity, b.velocity) for b, s in zip(spheres.bodies, replay.bodies))
    assert np.abs(change).max() < 1e-13
    sphere = sliding_sphere()
    before = angular_momentum_about_contact(sphere, [s3.State3D(b.velocity, b.omega) for b in sphere.bodies])
    after = angular_momentum_about_contact(sphere, drake3d.replay3d(sphere, preset).bodies)
    assert np.abs(after - before).max() < 1e-4
    corner = box_corner()
    assert s3.kinetic_energy(corner, drake3d.replay3d(corner, preset).bodies) < s3.kinetic_energy(corner)


@pytest.mark.parametrize(
    "scene", [tilted(s3.Capsule(0.4, 0.05)), tilted(s3.Cylinder(0.4, 0.05)), box_corner()], ids=str
)
def test_every_shape_lands_on_the_half_space(drake3d, scene):
    """Capsule (end cap), cylinder (rim point) and box (corner) on Drake's half-space:
    an upward impulse, and the overlap of the calibrated compliant contact, at most
    about C0 / omega = C0 x 100 steps x 1e-6 s / pi = 3.2e-5 m for C0 = 1 m/s
    (measured <= 3.0e-5 m), below 1e-4 m."""
    replay = drake3d.replay3d(scene, "accurate")
    assert replay.impulse[2] > 0.0
    assert 0.0 < replay.max_penetration < 1e-4


def test_presets_are_the_planar_adapters_plus_the_solvers(drake3d):
    from impactbench.engines import get_engine

    planar = get_engine("drake").presets()
    presets = drake3d.presets()
    assert {k: presets[k] for k in planar} == dict(planar)
    for approximation in ("sap", "lagged", "continuous"):
        variant = presets[f"accurate-{approximation}"]
        assert variant.params == {**planar["accurate"].params, "approximation": approximation}


def test_compare_replays_dart_and_drake_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    """``impactbench compare SCENE3D --engines dart,drake --json`` takes both from the registry."""
    pytest.importorskip("dartpy")
    from impactbench.cli import main

    path = tmp_path / "sphere.json"
    path.write_text(json.dumps(s3.scene_to_dict(sliding_sphere())))
    assert main(["compare", str(path), "--engines", "dart,drake", "--preset", "accurate", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for name, tolerance in (("dart", 2e-5), ("drake", 2e-4)):  # the CFM (1.6e-5), the compliance (9.0e-5)
        entry = out["engines"][name]
        assert entry["errors"]["velocity"] < tolerance
        assert len(entry["bodies"]) == 2 and entry["settings"]["preset"] == "accurate"
