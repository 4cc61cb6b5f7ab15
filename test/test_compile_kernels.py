"""scripts/compile_kernels.py, the step of .ci/run that compiles numba's kernels ahead: its
forecasts are valid command lines of tumble-forecast, and they choose the models they say."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

from tumble_ros.cli.forecast import build_model, build_parser, resolve_parameters

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "compile_kernels.py"


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("compile_kernels", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_each_run_is_a_valid_forecast_and_together_they_cover_the_models(tmp_path: Path) -> None:
    parser = build_parser()
    routes = set()
    for args in _script().forecast_runs(tmp_path):
        namespace = parser.parse_args(["--json", *args])  # exits 2 on a bad flag
        params = resolve_parameters(namespace)
        model, _ = build_model(params)  # reads the tables, the wind and the areas
        routes.add(
            (
                str(params["model.kind"]),
                model.uses_3d,
                bool(params["vehicle.aero_table"]),
                bool(params["wind.profile_csv"]),
                namespace.ensemble is not None,
            )
        )
    kinds = {route[0] for route in routes}
    assert kinds == {"exact", "free_fall"}
    assert {route[1] for route in routes} == {True, False}  # the 3-D and the planar kernels
    assert any(route[2] and route[4] for route in routes)  # a table in an ensemble
    assert any(route[3] and route[4] for route in routes)  # wind in an ensemble
