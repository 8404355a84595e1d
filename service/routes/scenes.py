"""``POST /compare``, ``GET /scenarios`` and ``GET /engines``."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from ..schemas import CompareRequest

router = APIRouter(tags=["engines"])


@router.post("/compare")
def compare(request: CompareRequest) -> dict[str, Any]:
    """Replay a scene in each engine; the object of ``impactbench compare --json``."""
    from impactbench.compare import compare as run_compare
    from impactbench.registry import scenario
    from impactbench.scene import scene_from_dict

    if (request.scene is None) == (request.scenario is None):
        raise HTTPException(status_code=422, detail="give exactly one of scene or scenario")
    try:
        scene = scene_from_dict(request.scene) if request.scene is not None else scenario(request.scenario or "")
        return run_compare(scene, engines=request.engines, preset=request.preset, settings=request.settings).to_dict()
    except (ValueError, TypeError) as error:
        raise HTTPException(status_code=422, detail=str(error)) from None


@router.get("/scenarios")
def scenarios() -> list[dict[str, Any]]:
    """Every registered scenario, with its tags."""
    from impactbench.registry import scenarios as all_scenarios
    from impactbench.scene import scene_to_dict

    return [scene_to_dict(scene) for scene in all_scenarios()]


@router.get("/engines")
def engines() -> list[dict[str, Any]]:
    """Each engine adapter: name, version and presets (or why it cannot load)."""
    from impactbench.engines import EngineError, engine_names, get_engine

    listing: list[dict[str, Any]] = []
    for name in engine_names():
        try:
            adapter = get_engine(name)
            presets = {key: value.to_dict() for key, value in adapter.presets().items()}
            listing.append({"name": name, "version": adapter.version, "presets": presets})
        except (ImportError, EngineError) as error:
            listing.append({"name": name, "error": str(error)})
    return listing
