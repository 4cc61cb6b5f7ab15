"""Entry point of ``ros2 run tumble_ros predictor`` (console script ``predictor``)."""

from __future__ import annotations

import gc
import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from tumble_ros.parameters import NODE_NAME, ParameterError

#: Executor threads: state, terminations, a waiting ~/terminate call, the timer and parameter
#: services can each hold one without starving the others.
EXECUTOR_THREADS = 5

#: Seconds between the interpreter's forced GIL hand-overs (Python's default is 5 ms). The
#: forecast worker gives the GIL up at every compiled kernel call and every publish and must win
#: it back from the executor threads; at 5 ms a hand-over can cost that much, which measured a
#: p95 of about 90 ms from termination to impact point (bench/bench_node.py), against a few ms
#: at 0.2 ms.
GIL_SWITCH_INTERVAL_S = 0.0002


def main(args: list[str] | None = None) -> int:
    """Run the predictor node until shutdown.

    Returns
    -------
    int
        0 after a normal shutdown (Ctrl-C, ``ros2 lifecycle``-less external shutdown), 1 when the
        start-up parameters are invalid (the reason is logged).
    """
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    rclpy.init(args=args)
    # Imported after init: loading the physics (numba) takes a moment, and an import error
    # should still be reported through a shut-down context.
    from tumble_ros.node.executor import PredictorExecutor
    from tumble_ros.node.predictor_node import PredictorNode

    node: PredictorNode | None = None
    executor: PredictorExecutor | None = None
    try:
        node = PredictorNode()
        # Everything loaded so far (rclpy, numba's dispatchers, the warmed-up model) lives as
        # long as the node: out of the collector's sight, a full collection no longer walks it
        # (about 25-30 ms with the GIL held, a pause for every thread, down to well under 1 ms).
        gc.collect()
        gc.freeze()
        executor = PredictorExecutor(num_threads=EXECUTOR_THREADS)
        executor.add_node(node)
        executor.spin()
    except ParameterError as exc:
        rclpy.logging.get_logger(NODE_NAME).fatal(f"invalid parameters: {exc}")
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
