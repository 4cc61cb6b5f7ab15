"""Parts of the node without a running predictor: the reception instant of a termination, where
``audit.path: auto`` puts the file, the faults that stay local, and the parameter values that
``configure`` refuses (held from start-up until set); the look-ahead of a footprint tick and the
digest of a refresh's input."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tumble_ros.forecast.planar_state import VehicleState
from tumble_ros.forecast.state_history import StateUnavailableError
from tumble_ros.forecast.termination_queue import PendingTerminations
from tumble_ros.node.footprint_ticks import FootprintTicks
from tumble_ros.node.footprint_worker import state_digest
from tumble_ros.node.guard import FaultGuard, FaultInjector, InjectedFaultError
from tumble_ros.node.outputs import audit_file, ros_log_directory
from tumble_ros.node.termination_intake import TerminationIntake

pytestmark = pytest.mark.ros


class FakeClock:
    """A node clock at a fixed instant: ROS time active (``use_sim_time``) or the system's."""

    def __init__(self, now_ns: int, sim_time: bool) -> None:
        self.ros_time_is_active = sim_time
        self._now_ns = now_ns

    def now(self) -> Any:
        return type("Time", (), {"nanoseconds": self._now_ns})()


def intake(clock: FakeClock) -> TerminationIntake:
    return TerminationIntake(
        lambda: clock,
        PendingTerminations(),
        recorder=None,  # type: ignore[arg-type]
        lifecycle=lambda: "active",
        context=lambda: None,
        values=dict,
        injector=FaultInjector(),
        stopping=threading.Event(),
        report=lambda: None,
    )


def test_on_the_system_clock_a_termination_is_at_the_middlewares_reception() -> None:
    now = 1_800_000_000 * 10**9
    info = {"received_timestamp": now - 40_000_000, "source_timestamp": now - 41_000_000}
    stamp_ns, received_s = intake(FakeClock(now, sim_time=False)).reception(info)
    assert stamp_ns == now - 40_000_000  # 40 ms in the reader's queue: its own instant kept
    # no reception stamp (or one from the future of this clock): the clock now
    assert intake(FakeClock(now, False)).reception({"received_timestamp": 0})[0] == now
    assert intake(FakeClock(now, False)).reception({"received_timestamp": now + 1})[0] == now


def test_under_sim_time_a_termination_is_at_the_clock_when_the_callback_starts() -> None:
    now = 5_000 * 10**9  # a simulated clock; the middleware stamps on the system clock
    info = {"received_timestamp": 1_800_000_000 * 10**9}
    assert intake(FakeClock(now, sim_time=True)).reception(info)[0] == now


def test_audit_path_auto_is_under_the_ros_log_directory(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "logs"))
    assert audit_file("auto") == tmp_path / "logs" / "tumble_ros" / "audit.jsonl"
    monkeypatch.delenv("ROS_LOG_DIR")
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "home"))
    assert ros_log_directory() == tmp_path / "home" / "log"
    monkeypatch.delenv("ROS_HOME")
    assert ros_log_directory() == Path.home() / ".ros" / "log"
    assert audit_file("") is None
    assert audit_file(str(tmp_path / "x.jsonl")) == tmp_path / "x.jsonl"


def test_a_guarded_fault_is_counted_logged_with_its_traceback_and_throttled() -> None:
    lines: list[str] = []
    counted: list[tuple[str, str]] = []
    after: list[int] = []
    logger = type("Logger", (), {"error": lambda self, text: lines.append(text)})()
    guard = FaultGuard(
        logger, lambda place, text: counted.append((place, text)), lambda: after.append(1)
    )
    injector = FaultInjector()

    def callback(msg: int) -> None:
        injector.check("pose_callback")

    wrapped = guard.callback("pose_callback", callback)
    injector.arm("pose_callback")
    wrapped(1)  # raises inside, stays inside
    wrapped(2)  # disarmed: fine
    assert counted == [
        (
            "pose_callback",
            "InjectedFaultError: injected fault at pose_callback (debug.inject_fault)",
        )
    ]
    assert len(lines) == 1 and "Traceback" in lines[0] and "the node goes on" in lines[0]
    assert after == [1]
    # a second fault at once: counted, its traceback not logged again (throttled)
    injector.arm("pose_callback")
    wrapped(3)
    assert len(counted) == 2 and len(lines) == 1
    with pytest.raises(InjectedFaultError):
        injector.arm("none")
        injector.arm("footprint_tick")
        injector.check("footprint_tick")


def test_a_start_up_value_the_schema_refuses_is_held_until_the_parameter_is_set() -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from tumble_ros.node.ros_parameters import SchemaParameters
    from tumble_ros.parameters import ParameterError

    context = Context()
    rclpy.init(context=context)
    node = Node(
        "predictor_schema_test",
        context=context,
        parameter_overrides=[
            Parameter("vehicle.mass_kg", value=0.0),
            Parameter("model.kind", value="warp"),
        ],
    )
    try:
        changes: list[Any] = []
        schema = SchemaParameters(node, changes.append)
        assert set(schema.startup_errors) == {"vehicle.mass_kg", "model.kind"}
        assert node.get_parameter("vehicle.mass_kg").value == 780000.0  # the default, held
        with pytest.raises(ParameterError, match=r"vehicle.mass_kg: must be > 0 kg \(got 0\)"):
            schema.configure()
        node.set_parameters([Parameter("vehicle.mass_kg", value=700000.0)])
        node.set_parameters([Parameter("model.kind", value="exact")])
        assert schema.startup_errors == {}
        config = schema.configure()
        assert config.model.body.mass_kg == 700000.0
        assert changes == []  # unconfigured changes are only checked: nothing to rebuild
        node.set_parameters([Parameter("vehicle.mass_kg", value=710000.0)])
        assert len(changes) == 1 and changes[0].model.body.mass_kg == 710000.0
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_configuration_loads_every_file_as_the_core_does_and_reuses_what_did_not_change(
    tmp_path: Path,
) -> None:
    import numpy as np

    from tumble_ros.node.ros_parameters import PredictorConfig
    from tumble_ros.parameters import ParameterError, default_parameters
    from tumble_ros.physics.fall import FallModel

    wind = tmp_path / "wind.csv"
    wind.write_text("altitude_m,east_m_s,north_m_s\n0,5,0\n10000,30,-10\n")
    values = {
        **default_parameters(),
        "wind.profile_csv": str(wind),
        "ensemble.wind_sigma_m_s": 2.0,
        "limits.geojson": "synthetic_limits.geojson",
        "risk.population_geojson": "synthetic_population.geojson",
    }
    config = PredictorConfig.build(values)
    core = FallModel.from_parameters(values)
    for mine, theirs in zip(
        config.model.wind.kernel_arrays(), core.wind.kernel_arrays(), strict=True
    ):
        np.testing.assert_array_equal(mine, theirs)  # the same profile, the same default sigma
    resources = config.resources
    assert resources.limits is not None and resources.population is not None
    assert resources.catalogue is not None
    # a change elsewhere reuses every file; a change of a file's parameter reads it again
    again = PredictorConfig.build({**values, "ensemble.seed": 7}, config)
    assert again.resources.wind is resources.wind and again.resources.limits is resources.limits
    wind.write_text("altitude_m,east_m_s,north_m_s\n0,1,1\n")
    moved = tmp_path / "wind2.csv"
    wind.rename(moved)
    changed = PredictorConfig.build({**values, "wind.profile_csv": str(moved)}, config)
    assert changed.resources.wind is not resources.wind
    with pytest.raises(ParameterError, match=r"wind.profile_csv: cannot read wind profile"):
        PredictorConfig.build({**values, "wind.profile_csv": str(tmp_path / "none.csv")})
    with pytest.raises(ParameterError, match=r"limits.geojson: "):
        PredictorConfig.build(
            {**values, "wind.profile_csv": "", "limits.geojson": str(tmp_path / "none.geojson")}
        )


# --------------------------------------------------------------------------------------------
# The footprint tick's look-ahead and the refresh's state digest
# --------------------------------------------------------------------------------------------


class AcceleratingHistory:
    """The node's state input for a vehicle at constant acceleration: ``lookup`` gives its
    exact state at any instant from ``first_s`` on, none before (as a history that starts)."""

    def __init__(self, acceleration: tuple[float, float, float], first_s: float) -> None:
        self.acceleration = np.array(acceleration)
        self.first_s = first_s
        self.velocity = np.array([300.0, 100.0, 500.0])
        self.position = np.array([1000.0, -2000.0, 30000.0])

    def state(self, t_s: float) -> VehicleState:
        a = self.acceleration
        return VehicleState(
            t_s,
            self.position + self.velocity * t_s + 0.5 * a * t_s * t_s,
            self.velocity + a * t_s,
            np.array([0.0, 0.0, 0.0, 1.0]),
            np.array([0.0, 0.01, 0.0]),
        )

    def lookup(self, t_s: float) -> Any:
        if t_s < self.first_s - 1e-9:
            raise StateUnavailableError("no_state", f"no state at {t_s} s")
        return type("Lookup", (), {"state": self.state(t_s), "stamp_s": t_s})()


def ticks_of(history: AcceleratingHistory, lead_s: float) -> FootprintTicks:
    ticks = FootprintTicks(
        node=None,
        state=history,  # type: ignore[arg-type]
        pending=PendingTerminations(),
        guard=FaultGuard(
            type("Logger", (), {"error": lambda self, text: None})(), lambda place, text: None
        ),
        injector=FaultInjector(),
        callback_group=None,
    )
    ticks.set_settings(lead_s=lead_s, max_age_s=1.0)
    return ticks


@pytest.mark.parametrize("first_s", [0.0, 9.5])
def test_the_look_ahead_of_a_tick_follows_the_measured_acceleration(first_s: float) -> None:
    # Under thrust at 3 g: footprint.lead_s ahead the state is p + v dt + a dt^2/2, v + a dt,
    # exact to rounding for a constant acceleration (the least-squares slope of a straight
    # velocity line), whether the history holds the whole second before the tick or half of it.
    history = AcceleratingHistory((5.0, 0.0, 29.4), first_s)
    tick_s, lead_s = 10.0, 2.0
    ahead = ticks_of(history, lead_s)._lead(history.lookup(tick_s))
    expected = history.state(tick_s + lead_s)
    assert ahead is not None
    np.testing.assert_allclose(ahead.position_m, expected.position_m, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ahead.velocity_m_s, expected.velocity_m_s, rtol=0, atol=1e-9)
    # stamped lead_s ahead; the attitude and the rate are held
    assert ahead.stamp_s == pytest.approx(tick_s + lead_s, abs=1e-12)
    np.testing.assert_array_equal(ahead.orientation_xyzw, expected.orientation_xyzw)
    np.testing.assert_array_equal(ahead.angular_velocity_rad_s, [0.0, 0.01, 0.0])


def test_no_look_ahead_without_lead_or_without_a_second_state() -> None:
    history = AcceleratingHistory((0.0, 0.0, 10.0), first_s=10.0)
    assert ticks_of(history, 2.0)._lead(history.lookup(10.0)) is None  # one state only
    assert ticks_of(history, 0.0)._lead(history.lookup(10.5)) is None  # footprint.lead_s 0


def test_the_state_digest_tells_inputs_apart() -> None:
    history = AcceleratingHistory((0.0, 0.0, 10.0), first_s=0.0)
    state, lead = history.state(5.0), history.state(7.0)
    again = history.state(5.0)
    assert state_digest(state, lead) == state_digest(again, history.state(7.0))
    assert state_digest(state) != state_digest(state, lead)
    moved = VehicleState(
        5.0,
        state.position_m + [0.0, 0.0, 1e-9],
        state.velocity_m_s,
        state.orientation_xyzw,
        state.angular_velocity_rad_s,
    )
    assert state_digest(moved, lead) != state_digest(state, lead)
    assert len(state_digest(state)) == 16
