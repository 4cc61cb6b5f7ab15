"""The table of every parameter of the node and the command-line tools.

One entry per parameter: type, unit, range and meaning (`ParameterSpec`). The node declares
its ROS parameters from it, the command line validates ``--params``/``--set`` with it, and the
README's parameter table is generated from it (``python -m tumble_ros.parameters``). The
default *values* are in ``config/predictor.yaml``. Parameters that no longer exist are listed
with what replaced them. This module imports no ROS code.
"""

from __future__ import annotations

from typing import Any

from tumble_ros.parameter_spec import ParameterSpec


def _spec(name: str, type_: type, description: str, units: str = "", **kw: Any) -> ParameterSpec:
    return ParameterSpec(name=name, type=type_, description=description, units=units, **kw)


_POSITIVE = {"minimum": 0.0, "exclusive_minimum": True}

PARAMETERS: dict[str, ParameterSpec] = {
    s.name: s
    for s in (
        _spec("world_frame", str, "frame id of the ENU world frame (origin at the launch site)"),
        _spec("body_frame", str, "frame id of the vehicle body (twists in it are rotated)"),
        _spec(
            "origin.latitude_deg",
            float,
            "geodetic latitude of the world frame origin (WGS-84)",
            "deg",
            minimum=-90.0,
            maximum=90.0,
        ),
        _spec(
            "origin.longitude_deg",
            float,
            "geodetic longitude of the world frame origin (WGS-84)",
            "deg",
            minimum=-180.0,
            maximum=180.0,
        ),
        _spec(
            "origin.altitude_m",
            float,
            "height of the world frame origin above the WGS-84 ellipsoid",
            "m",
            minimum=-500.0,
            maximum=10000.0,
        ),
        _spec(
            "ground_altitude_m",
            float,
            "ground height above the WGS-84 ellipsoid; impact = crossing it downward "
            "(flat Earth: world z = ground_altitude_m - origin.altitude_m)",
            "m",
            minimum=-500.0,
            maximum=10000.0,
        ),
        _spec("vehicle.mass_kg", float, "mass of the falling body", "kg", **_POSITIVE),
        _spec("vehicle.radius_m", float, "body radius R (reference area pi R^2)", "m", **_POSITIVE),
        _spec("vehicle.length_m", float, "reference length l (the body length)", "m", **_POSITIVE),
        _spec(
            "vehicle.cp_offset_m",
            float,
            "the paper's a: centre of pressure minus centre of mass along the nose axis; "
            "a < 0 (behind) is statically stable",
            "m",
            minimum=-1000.0,
            maximum=1000.0,
        ),
        _spec(
            "vehicle.cl_alpha",
            float,
            "lift-curve slope C_L_alpha",
            "1/rad",
            minimum=-100.0,
            maximum=100.0,
        ),
        _spec("vehicle.cd0", float, "friction drag C_D0", "", minimum=0.0, maximum=100.0),
        _spec(
            "vehicle.k_induced",
            float,
            "induced-drag factor K (C_D += K C_L^2)",
            "",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "vehicle.reference_area_m2",
            float,
            "reference area override; 0 = pi R^2",
            "m^2",
            minimum=0.0,
        ),
        _spec(
            "vehicle.radius_of_gyration_m",
            float,
            "pitch radius of gyration override; 0 = sqrt(r1 r2) of eqs. 60-61",
            "m",
            minimum=0.0,
        ),
        _spec(
            "vehicle.aero_table",
            str,
            "CSV of alpha_deg, cl, cd, cm over 0-360 deg; empty = the paper's analytic "
            "coefficients (eqs. 17, 19, 23)",
        ),
        _spec(
            "model.kind",
            str,
            "exact = rigid body with gravity (planar on a flat Earth in still air, 3-D on the "
            "round Earth or in wind); free_fall = the paper's third-order model",
            choices=("exact", "free_fall"),
        ),
        _spec(
            "model.root",
            str,
            "free_fall only: physical, or the paper's plus / minus root of eq. 27",
            choices=("physical", "plus", "minus"),
        ),
        _spec(
            "model.wake",
            str,
            "eq. 23 wake drag with abs(sin alpha), as printed (signed), or none (off)",
            choices=("abs", "signed", "off"),
        ),
        _spec(
            "model.earth",
            str,
            "round = WGS-84, rotating, J2 gravity (3-D tumbling body); flat = constant gravity, "
            "no rotation; auto = round for exact, flat for free_fall (round + free_fall is "
            "refused)",
            choices=("auto", "round", "flat"),
        ),
        _spec(
            "model.gravity_m_s2",
            float,
            "constant gravity of the flat Earth",
            "m/s^2",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "model.max_fall_time_s",
            float,
            "give up (no impact) after this fall time",
            "s",
            minimum=0.0,
            maximum=100000.0,
            exclusive_minimum=True,
        ),
        _spec(
            "model.rtol",
            float,
            "relative tolerance of the Dormand-Prince integrator",
            "",
            minimum=1e-13,
            maximum=1e-3,
        ),
        _spec(
            "model.max_step_s",
            float,
            "largest integration step; 0 = unlimited",
            "s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.size",
            int,
            "members of the dispersed debris ensemble (1 = nominal only)",
            "",
            minimum=1,
            maximum=100000,
        ),
        _spec("ensemble.seed", int, "seed of the ensemble sampling", "", minimum=0),
        _spec(
            "ensemble.position_sigma_m",
            float,
            "1-sigma error of the vehicle position, per axis",
            "m",
            minimum=0.0,
            maximum=10000.0,
        ),
        _spec(
            "ensemble.velocity_sigma_m_s",
            float,
            "1-sigma error of the vehicle velocity, per axis",
            "m/s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.state_covariance",
            str,
            "what the pre-breakup position and velocity are dispersed with: auto = the "
            "tracker's covariance (Odometry, NavSatFix, fix velocity) where it is usable, else "
            "position_sigma_m / velocity_sigma_m_s; parameters = always those; message = as "
            "auto, a fallback is a warning",
            choices=("auto", "parameters", "message"),
        ),
        _spec(
            "ensemble.alpha0_spread_deg",
            float,
            "half-width of the uniform angle-of-attack dispersion at breakup; 180 = any",
            "deg",
            minimum=0.0,
            maximum=180.0,
        ),
        _spec(
            "ensemble.rate_sigma_deg_s",
            float,
            "1-sigma pitch-rate dispersion at breakup",
            "deg/s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.mass_sigma",
            float,
            "log-normal sigma of the mass factor within a class",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.drag_sigma",
            float,
            "log-normal sigma of the drag factor (C_D)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.lift_sigma",
            float,
            "log-normal sigma of the lift factor (C_L)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.moment_sigma",
            float,
            "log-normal sigma of the pitching-moment factor (C_M slope)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.density_sigma",
            float,
            "log-normal sigma of the air-density factor",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.wind_sigma_m_s",
            float,
            "1-sigma wind dispersion per horizontal component at every height, for a wind "
            "profile without sigma columns (each member draws once, fully correlated in height)",
            "m/s",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "wind.profile_csv",
            str,
            "CSV of altitude_m,east_m_s,north_m_s[,sigma_east_m_s,sigma_north_m_s] (ellipsoidal "
            "heights; linear between rows, constant beyond); empty = still air",
        ),
        _spec(
            "iip.rate_hz",
            float,
            "largest refresh rate of the vacuum instantaneous impact point (debris/iip), on "
            "the node's clock",
            "Hz",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "ensemble.debris_catalogue",
            str,
            "CSV of the breakup's debris classes (docs/risk.md); a bare name is a shipped file; "
            "empty = the intact vehicle",
        ),
        _spec(
            "footprint.rate_hz",
            float,
            "refresh rate of the rolling footprint and the IIP while state flows; 0 = off",
            "Hz",
            minimum=0.0,
            maximum=50.0,
        ),
        _spec(
            "footprint.window_s",
            float,
            "the rolling footprint is the union over the states of the last window_s",
            "s",
            minimum=0.0,
            maximum=3600.0,
        ),
        _spec(
            "footprint.margin_m",
            float,
            "buffer added around the footprint",
            "m",
            minimum=0.0,
            maximum=100000.0,
        ),
        _spec(
            "footprint.containment",
            float,
            "fraction of the impact distribution the footprint must hold (members that do not "
            "land count as not held)",
            "",
            minimum=0.5,
            maximum=1.0,
        ),
        _spec(
            "footprint.confidence",
            float,
            "probability that the footprint holds footprint.containment (distribution-free; "
            "a smaller ensemble reports the confidence it achieves)",
            "",
            minimum=0.0,
            exclusive_minimum=True,
            maximum=0.999999,
        ),
        _spec(
            "footprint.ensemble_size",
            int,
            "members of the live footprint's ensemble (1 = nominal only); (0.997, 0.95) takes "
            "1997: half calibrate, all of those kept",
            "",
            minimum=1,
            maximum=100000,
        ),
        _spec(
            "footprint.lead_s",
            float,
            "the rolling footprint also covers the state this far ahead of the newest, "
            "extrapolated with its measured acceleration (command and data delay)",
            "s",
            minimum=0.0,
            maximum=60.0,
        ),
        _spec(
            "footprint.hull",
            str,
            "shape around the contained impact points",
            choices=("convex", "concave"),
        ),
        _spec(
            "footprint.concave_ratio",
            float,
            "concave hull only: shapely's ratio (0 = most concave, 1 = convex)",
            "",
            minimum=0.0,
            maximum=1.0,
        ),
        _spec(
            "footprint.rtol",
            float,
            "relative tolerance of the footprint ensemble's integration (model.rtol is the "
            "termination's); its impacts move by far less than the footprint's sampling error",
            "",
            minimum=1e-13,
            maximum=1e-3,
        ),
        _spec(
            "state.max_age_s",
            float,
            "pose/twist older than this at a termination are stale",
            "s",
            **_POSITIVE,
            maximum=3600.0,
        ),
        _spec(
            "state.source",
            str,
            "the vehicle-state input: pose_twist = vehicle/pose + vehicle/twist; odometry = "
            "vehicle/odom; gnss = vehicle/fix + vehicle/fix_velocity + vehicle/imu (the others "
            "are not subscribed)",
            choices=("pose_twist", "odometry", "gnss"),
        ),
        _spec(
            "console.port",
            int,
            "TCP port of the Foxglove WebSocket console (foxglove.sdk.v1); 0 = off",
            minimum=0,
            maximum=65535,
        ),
        _spec(
            "console.host",
            str,
            "address the console listens on: 127.0.0.1 keeps it on this machine, "
            "0.0.0.0 exposes it to the network",
        ),
        _spec(
            "limits.geojson",
            str,
            "GeoJSON of keep-out areas and corridors (docs/risk.md); a bare name is a shipped "
            "file; empty = none",
        ),
        _spec(
            "limits.horizon_s",
            float,
            "the IIP's track is extrapolated this far for the time to violation",
            "s",
            **_POSITIVE,
            maximum=3600.0,
        ),
        _spec(
            "limits.warning_s",
            float,
            "a time to violation below this raises the alarm state to warning",
            "s",
            minimum=0.0,
            maximum=3600.0,
        ),
        _spec(
            "risk.population_geojson",
            str,
            "GeoJSON of population polygons for the casualty expectation; a bare name is a "
            "shipped file; empty = no risk estimate",
        ),
        _spec(
            "risk.limit",
            float,
            "conditional expected casualties above which the risk is flagged; 1e-2 is the "
            "criterion of 14 CFR 450.101(c)",
            "",
            **_POSITIVE,
            maximum=1e6,
        ),
        _spec(
            "autostart",
            bool,
            "node only: configure and activate at start-up (lifecycle); false = wait for "
            "predictor/change_state",
        ),
        _spec(
            "audit.path",
            str,
            "node only: JSON Lines file that every termination record is appended to; auto = "
            "tumble_ros/audit.jsonl under the ROS log directory; empty = no file",
        ),
        _spec(
            "audit.max_bytes",
            int,
            "node only: the audit file rotates before it would exceed this size",
            "B",
            minimum=1000,
            maximum=10**12,
        ),
        _spec(
            "audit.keep",
            int,
            "node only: rotated audit files kept besides the current one",
            "",
            minimum=1,
            maximum=1000,
        ),
        _spec(
            "debug.inject_fault",
            str,
            "tests only: each change to a place arms one exception there (docs/node.md); "
            "none = off",
            choices=(
                "none",
                "pose_callback",
                "termination_callback",
                "termination_worker",
                "diagnostics_timer",
                "footprint_tick",
                "footprint_publish",
                "footprint_process",
            ),
        ),
    )
}


#: Parameters that no longer exist, with what replaced them: a value for one is refused with
#: this message rather than as an unknown name, so that an old parameter file says what to do.
RETIRED_PARAMETERS: dict[str, str] = {
    "ensemble.fragment_mass_fractions": (
        "ensemble.fragment_mass_fractions is retired: the debris classes are the rows of the CSV "
        "that ensemble.debris_catalogue names (mass, area, factors, count per class; "
        "docs/risk.md)"
    ),
    "ensemble.fragment_weights": (
        "ensemble.fragment_weights is retired: each class of ensemble.debris_catalogue is drawn "
        "in proportion to its count of pieces (docs/risk.md)"
    ),
    "ensemble.delta_v_sigma_m_s": (
        "ensemble.delta_v_sigma_m_s is retired: the breakup velocity is each class's "
        "delta_v_sigma_m_s column in ensemble.debris_catalogue (the intact vehicle gets none; "
        "docs/risk.md)"
    ),
}
