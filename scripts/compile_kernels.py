"""Compile the package's numba kernels into numba's cache, as a step of the installation.

The kernels compile on their first use and are cached on disk (``NUMBA_CACHE_DIR``, which
``scripts/setup_env.sh`` sets); from a cold cache that takes minutes, one processor's worth.
This runs the forecasts that use them, without ROS and in one process: the planar and the 3-D
models on both Earths, with and without wind and an aerodynamic table, the paper's free-fall
model, the debris ensemble with its footprint, limits and risk, and the vacuum IIP. It imports
the package the environment puts first on the path (the colcon install, after ``source
scripts/setup_env.sh``), whose files the cached kernels belong to.

.ci/run runs it for both of its venvs at once, one per processor, before the two test suites:
each suite then loads its kernels from the cache instead of compiling them one after another
between tests. A kernel this misses is compiled where it is first used, as before.

    source scripts/setup_env.sh && python scripts/compile_kernels.py
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
import time
from pathlib import Path


def aero_table(path: Path) -> Path:
    """The default vehicle's analytic coefficients (`aerodynamics.coefficients`, eqs. 16-23)
    tabulated every 10 deg, as a CSV file."""
    import numpy as np

    from tumble_ros.parameters import default_parameters
    from tumble_ros.physics.aerodynamics import coefficients
    from tumble_ros.physics.body import Body

    body = Body.from_parameters(default_parameters())
    alpha_deg = np.arange(0.0, 360.0, 10.0)
    cl, cd, cm, _ = coefficients(
        np.radians(alpha_deg), body.cl_alpha, body.cm_alpha, body.cd0, body.k_induced
    )
    rows = ["alpha_deg,cl,cd,cm"]
    rows += [
        f"{a:g},{float(lift)!r},{float(drag)!r},{float(moment)!r}"
        for a, lift, drag, moment in zip(alpha_deg, cl, cd, cm, strict=True)
    ]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def wind_profile(path: Path) -> Path:
    """A wind profile with sigma columns (a CSV file)."""
    rows = ["altitude_m,east_m_s,north_m_s,sigma_east_m_s,sigma_north_m_s"]
    rows += [f"{z},{5.0 + z / 1000.0},{-2.0},1.0,1.0" for z in (0, 1000, 5000, 20000, 80000)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def forecast_runs(work: Path) -> list[list[str]]:
    """The ``tumble-forecast`` command lines that between them use every kernel."""
    table = aero_table(work / "aero.csv")
    wind = wind_profile(work / "wind.csv")
    # bare names: the files shipped in the package data
    areas = ["--limits", "synthetic_limits.geojson"]
    people = ["--population", "synthetic_population.geojson"]
    high = ["--z0-m", "60000", "--speed-m-s", "1500", "--gamma0-deg", "25"]
    return [
        [],  # the default: the exact model, the round Earth (3-D), the vacuum IIP
        ["--set", "model.earth=flat"],  # the planar exact model
        ["--model", "free_fall"],
        ["--model", "free_fall", "--root", "plus"],
        ["--set", f"vehicle.aero_table={table}"],
        ["--set", f"vehicle.aero_table={table}", "--set", "model.earth=flat"],
        ["--wind", str(wind)],
        ["--wind", str(wind), "--set", "model.earth=flat"],
        ["--ensemble", "64", *areas, *people],
        ["--ensemble", "64", "--set", "model.earth=flat", *areas, *people],
        ["--ensemble", "64", "--set", f"vehicle.aero_table={table}"],
        ["--ensemble", "64", "--wind", str(wind)],
        ["--ensemble", "64", *high],
        ["--ensemble", "1"],  # one member: the serial batch kernels
        ["--ensemble", "1", "--set", "model.earth=flat"],
        [*areas],
        ["--csv", str(work / "fall.csv")],
        ["--csv", str(work / "fall_flat.csv"), "--set", "model.earth=flat"],
    ]


def main() -> int:
    import tumble_ros
    from tumble_ros.cli.forecast import main as forecast

    print(f"compile_kernels: {Path(tumble_ros.__file__).parent} into", end=" ")
    print(os.environ.get("NUMBA_CACHE_DIR", "numba's default cache"), flush=True)
    started = time.perf_counter()
    failed = 0
    with tempfile.TemporaryDirectory(prefix="tumble_kernels_") as tmp:
        for args in forecast_runs(Path(tmp)):
            began = time.perf_counter()
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = forecast(["--json", *args])
            # 1 is a forecast that did not land (still compiled); 2 a usage error of this script
            if code == 2:
                failed += 1
                print(f"  {' '.join(args)}: {err.getvalue().strip()}", file=sys.stderr)
            print(f"  {time.perf_counter() - began:6.1f} s  {' '.join(args) or '(defaults)'}")
    print(f"compile_kernels: {time.perf_counter() - started:.0f} s", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
