"""``GET /scenarios``: the registered scenarios."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

router = APIRouter(tags=["scenes"])


@router.get("/scenarios", response_model=list[dict[str, Any]])
def scenarios() -> list[dict[str, Any]]:
    """Every registered scenario as its scene JSON (name, bodies, e, mu, mu_static)."""
    from impactbench.registry import scenarios as all_scenarios
    from impactbench.scene import scene_to_dict

    return [scene_to_dict(scene) for scene in all_scenarios()]
