"""``POST /solve/batch``: many impacts in one request, in three forms.

- column-wise JSON ``{"columns": {...}, "law": ..}``, the shape of
  ``impactbench.solve_batch``, answered column-wise through it;
- list-form JSON ``{"impacts": [{solve request}, ...]}``, answered one
  outcome (or error) per impact;
- NPZ (``Content-Type: application/x-npz``): one array per input column
  (and optionally a 0-d string array ``law``), answered as NPZ of the
  ``solve_batch`` arrays (numeric codes, NaN in invalid rows).

Before the JSON body is parsed its values are counted (commas, a cheap byte
scan) against :data:`VALUES_PER_ROW`; it is then parsed with orjson (which
refuses NaN and Infinity tokens) and the row caps are checked on the parsed
lists before any validation or copying.
"""

from __future__ import annotations

import io
import math
import zipfile
from typing import Any

import numpy as np
import orjson
from fastapi import APIRouter, Depends, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import ValidationError

import impactbench
from impactbench.batch import DIAGRAMS, REASONS
from impactbench.routh import LAWS, REGIMES

from ..access import get_config, require_token
from ..bodies import body_doc, ref
from ..config import ServiceConfig
from ..errors import ApiError, json_response
from ..schemas import BatchColumnsRequest, BatchColumnsResponse, BatchImpactsRequest, BatchImpactsResponse
from . import PROTECTED
from .solve import solve_request

router = APIRouter(tags=["solve"])

NPZ = "application/x-npz"
_COLUMNS = tuple(BatchColumnsRequest.model_fields["columns"].annotation.model_fields)  # type: ignore[union-attr]
_REQUIRED = ("m1", "k1", "m2", "k2", "e", "mu")
_DEFAULTS = {name: 0.0 for name in ("x1", "y1", "u1", "v1", "w1", "x2", "y2", "u2", "v2", "w2")}
_OUTPUTS = ("I_N", "I_F", "u1", "v1", "w1", "u2", "v2", "w2", "S_end", "C_end", "energy_loss")
_REGIME_NAMES = np.array([*REGIMES, None], dtype=object)  # code -1 (invalid) picks the last
_DIAGRAM_NAMES = np.array([*DIAGRAMS, *([None] * (256 - len(DIAGRAMS)))], dtype=object)
_REASON_NAMES = np.array([None, *REASONS[1:]], dtype=object)


_NPZ_BODY = {"schema": {"type": "string", "format": "binary", "description": "numpy.savez of the input columns"}}


@router.post(
    "/solve/batch",
    openapi_extra=body_doc(BatchColumnsRequest, BatchImpactsRequest, extra={NPZ: _NPZ_BODY}),
    dependencies=[Depends(require_token)],
    responses={
        200: {
            "description": "column-wise, list-form or NPZ answer (the form of the request)",
            "content": {
                "application/json": {
                    "schema": {
                        "anyOf": [
                            ref(BatchColumnsResponse, "serialization"),
                            ref(BatchImpactsResponse, "serialization"),
                        ]
                    }
                },
                NPZ: {"schema": {"type": "string", "format": "binary"}},
            },
        },
        **PROTECTED,
    },
)
async def solve_batch(request: Request) -> Response:
    """Solve many impacts: column-wise through ``solve_batch``, list-form one by one, or NPZ."""
    config = get_config(request)
    body = await request.body()
    content_type = request.headers.get("content-type", "application/json").split(";")[0].strip().lower()
    if content_type == NPZ:
        return await run_in_threadpool(_npz_batch, body, config)
    if content_type not in ("application/json", ""):
        raise ApiError.invalid(None, f"Content-Type must be application/json or {NPZ}, got {content_type!r}")
    return await run_in_threadpool(_json_batch, body, config)


VALUES_PER_ROW = 20
"""A JSON batch may hold at most this many values per allowed row (17 columns, or about 20 per
impact of the list form), counted by its commas before it is parsed: the parse then stays within
a few hundred bytes of memory per allowed row, whatever the body's shape."""


def _json_batch(body: bytes, config: ServiceConfig) -> Response:
    limit = VALUES_PER_ROW * config.max_batch_rows + 1000
    if body.count(b",") > limit:
        detail = (
            f"request body holds more than {limit} JSON values, {VALUES_PER_ROW} per allowed row "
            "(IMPACTBENCH_MAX_BATCH_ROWS)"
        )
        raise ApiError(413, detail, headers={"Connection": "close"})
    try:
        data = orjson.loads(body)
    except orjson.JSONDecodeError as error:
        raise ApiError.invalid(None, f"not valid JSON: {error}") from None
    if isinstance(data, dict) and "columns" in data:
        return json_response(_columns_batch(data, config, body))
    if isinstance(data, dict) and "impacts" in data:
        return json_response(_impacts_batch(data, config))
    raise ApiError.invalid(None, "give either columns (column-wise) or impacts (a list of impacts)")


def _validate(model: Any, data: Any) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise RequestValidationError(error.errors(include_url=False)) from None


def _check_rows(name: str, rows: int, limit: int, variable: str) -> None:
    if rows > limit:
        raise ApiError.invalid(name, f"{rows} rows, more than the limit of {limit} ({variable})")


def _columns_batch(data: dict[str, Any], config: ServiceConfig, body: bytes) -> dict[str, Any]:
    columns = data.get("columns")
    if isinstance(columns, dict):
        for name, value in columns.items():
            if isinstance(value, list):
                _check_rows(f"columns.{name}", len(value), config.max_batch_rows, "IMPACTBENCH_MAX_BATCH_ROWS")
    arrays = _fast_columns(data, body)
    if arrays is None:  # anything unusual: full validation, which names the offending field
        request = _validate(BatchColumnsRequest, data)
        arrays = {name: _column(name, getattr(request.columns, name)) for name in _COLUMNS}
        law, outputs = request.law, request.outputs
    else:
        law, outputs = data.get("law", "poisson"), data.get("outputs", "basic")
    _same_length(arrays)
    return _columns_answer(_solve(arrays, law), everything=outputs == "all")


def _fast_columns(data: dict[str, Any], body: bytes) -> dict[str, Any] | None:
    """The columns as float64 arrays straight from the parsed lists, or None when
    the request needs the full validation: a JSON boolean anywhere in the body
    (numpy would take it as 0 or 1), a list that is not all numbers, a key or
    value of another kind, a missing column."""
    columns = data.get("columns")
    if (
        set(data) - {"columns", "law", "outputs"}
        or not isinstance(columns, dict)
        or b"true" in body
        or b"false" in body
    ):
        return None
    if data.get("outputs", "basic") not in ("basic", "all"):
        return None
    if set(columns) - set(_COLUMNS) or not set(_REQUIRED) <= set(columns) or data.get("law", "poisson") not in LAWS:
        return None
    arrays: dict[str, Any] = {}
    for name in _COLUMNS:
        value = columns.get(name, _DEFAULTS.get(name))
        if isinstance(value, list):
            try:
                array = np.array(value)
            except (ValueError, TypeError, OverflowError):  # ragged or mixed: let validation name it
                return None
            if array.ndim != 1 or array.dtype.kind not in "iuf":
                return None
            arrays[name] = array.astype(np.float64, copy=False)
        elif isinstance(value, (int, float)) or (value is None and name in ("m1", "m2", "mu_static")):
            arrays[name] = _column(name, value)
        else:
            return None
    return arrays


def _column(name: str, value: Any) -> Any:
    """One validated column: a float, an array, ``inf`` for an immovable body, None for mu_static = mu."""
    if value is None:
        return math.inf if name in ("m1", "m2") else None
    if value == "inf":
        return math.inf
    if isinstance(value, list):
        if name in ("m1", "m2") and not all(type(x) in (float, int) for x in value):
            value = [math.inf if x is None or x == "inf" else x for x in value]
        return np.array(value, dtype=np.float64)
    return float(value)


def _same_length(arrays: dict[str, Any]) -> None:
    lengths = {name: len(a) for name, a in arrays.items() if isinstance(a, np.ndarray) and a.ndim == 1}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{name} {n}" for name, n in lengths.items())
        raise ApiError.invalid(None, f"columns given as lists must all have one length; got {listed}")


def _solve(arrays: dict[str, Any], law: str) -> dict[str, np.ndarray]:
    try:
        return impactbench.solve_batch(**arrays, law=law)
    except ValueError as error:
        raise ApiError.invalid(None, str(error)) from None


def _columns_answer(result: dict[str, np.ndarray], *, everything: bool) -> dict[str, Any]:
    reason = np.atleast_1d(result["reason"])
    names = _OUTPUTS if everything else _OUTPUTS[:8]
    columns: dict[str, Any] = {name: np.atleast_1d(result[name]) for name in names}
    columns["regime"] = _REGIME_NAMES[np.atleast_1d(result["regime"])].tolist()
    if everything:
        columns["diagram"] = _DIAGRAM_NAMES[np.atleast_1d(result["diagram"])].tolist()
        columns["energy_gain_warning"] = np.atleast_1d(result["energy_gain_warning"])
    columns["valid"] = np.atleast_1d(result["valid"])
    columns["reason"] = _REASON_NAMES[reason].tolist()
    return {"columns": columns, "count": int(reason.size), "invalid": int((reason != 0).sum())}


def _impacts_batch(data: dict[str, Any], config: ServiceConfig) -> dict[str, Any]:
    impacts = data.get("impacts")
    if isinstance(impacts, list):
        _check_rows("impacts", len(impacts), config.max_batch_impacts, "IMPACTBENCH_MAX_BATCH_IMPACTS")
    request = _validate(BatchImpactsRequest, data)
    results: list[dict[str, Any]] = []
    for i, item in enumerate(request.impacts):
        try:
            results.append(solve_request(item).to_dict())
        except ApiError as error:
            results.append({"error": f"impacts[{i}]: {error.detail}"})
    return {"results": results, "count": len(results), "errors": sum("error" in r for r in results)}


def _npz_batch(body: bytes, config: ServiceConfig) -> Response:
    arrays, law = _read_npz(body, config.max_batch_rows)
    missing = [name for name in ("m1", "k1", "m2", "k2", "e", "mu") if name not in arrays]
    if missing:
        raise ApiError(422, f"missing column(s) {', '.join(missing)}", [(name, "required") for name in missing])
    _same_length(arrays)
    result = _solve(arrays, law)
    out = io.BytesIO()
    np.savez(out, **{name: np.atleast_1d(value) for name, value in result.items()})  # type: ignore[arg-type]
    return Response(out.getvalue(), media_type=NPZ)


def _read_npz(body: bytes, max_rows: int) -> tuple[dict[str, Any], str]:
    """The arrays of an NPZ body, checked (names, sizes before reading, real dtypes, 0-d or 1-d)."""
    try:
        with zipfile.ZipFile(io.BytesIO(body)) as archive:
            infos = archive.infolist()
    except (zipfile.BadZipFile, ValueError, OSError) as error:
        raise ApiError.invalid(None, f"not an NPZ archive: {error}") from None
    allowed = {*_COLUMNS, "law"}
    for info in infos:
        name = info.filename.removesuffix(".npy")
        if name not in allowed:
            raise ApiError.invalid(name, f"unknown column; expected {', '.join(sorted(allowed))}")
        if info.file_size > 8 * max_rows + 4096:
            raise ApiError.invalid(name, f"more than the limit of {max_rows} rows (IMPACTBENCH_MAX_BATCH_ROWS)")
    try:
        with np.load(io.BytesIO(body), allow_pickle=False) as npz:
            raw = {name: npz[name] for name in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as error:
        raise ApiError.invalid(None, f"unreadable NPZ member: {error}") from None
    law = "poisson"
    if "law" in raw:
        law_array = raw.pop("law")
        if law_array.dtype.kind != "U" or law_array.ndim != 0:
            raise ApiError.invalid("law", "must be a 0-d string array")
        law = str(law_array)
    arrays: dict[str, Any] = {}
    for name, array in raw.items():
        if array.dtype.kind not in "iuf" or array.ndim > 1:
            raise ApiError.invalid(name, f"must be a 0-d or 1-d array of real numbers, got {array.dtype} {array.shape}")
        _check_rows(name, array.size, max_rows, "IMPACTBENCH_MAX_BATCH_ROWS")
        arrays[name] = array.astype(np.float64, copy=False)
    return arrays, law
