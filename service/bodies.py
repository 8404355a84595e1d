"""JSON request bodies: parsed and validated in one pass by pydantic's own parser.

Routes read the raw body and call :func:`parse`, so the same code serves the
FastAPI route and the edge's fast path (:mod:`impactbench.service.edge`);
:func:`body_doc` documents the body in the OpenAPI document, by reference to
the model (the app adds every model in :data:`DOCUMENTED` to its components).
"""

from __future__ import annotations

from typing import Any, TypeVar

from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ValidationError

__all__ = ["DOCUMENTED", "body_doc", "parse", "ref"]

Model = TypeVar("Model", bound=BaseModel)

DOCUMENTED: list[tuple[type[BaseModel], str]] = []
"""(model, "validation" | "serialization") referenced by hand from the OpenAPI document."""


def parse(model: type[Model], body: bytes) -> Model:
    """The model of a JSON body; RequestValidationError (422, fields named) otherwise."""
    try:
        return model.model_validate_json(body)
    except ValidationError as error:
        raise RequestValidationError(error.errors(include_url=False)) from None


def ref(model: type[BaseModel], mode: str = "validation") -> dict[str, str]:
    """A ``$ref`` to ``model`` in the document's components (and remember to put it there)."""
    if (model, mode) not in DOCUMENTED:
        DOCUMENTED.append((model, mode))
    return {"$ref": f"#/components/schemas/{model.__name__}"}


def body_doc(*models: type[BaseModel], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """``openapi_extra`` for a route whose JSON body is one of ``models``."""
    schema = ref(models[0]) if len(models) == 1 else {"anyOf": [ref(m) for m in models]}
    content: dict[str, Any] = {"application/json": {"schema": schema}, **(extra or {})}
    return {"requestBody": {"required": True, "content": content}}
