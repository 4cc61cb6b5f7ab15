"""The QoS with which a bench script's probe node talks to the predictor.

Reliable, so that it matches both the predictor's reliable and its best-effort endpoints; keep
last ``depth``; transient local where the predictor latches its output (``debris/*``), volatile
otherwise. Shared by bench/bench_node.py and bench/soak.py.
"""

from __future__ import annotations

from typing import Any


def reliable_qos(depth: int, transient_local: bool = False) -> Any:
    """A reliable, keep-last QoS profile.

    Parameters
    ----------
    depth
        History depth.
    transient_local
        Transient-local durability (to receive the last latched message on subscribing);
        volatile when false.

    Returns
    -------
    rclpy.qos.QoSProfile
        The profile. rclpy is imported on the first call, so that this module may be imported
        before `predictor_process.configure_environment` has run.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if transient_local
        else DurabilityPolicy.VOLATILE,
    )
