"""Command-line tools: tumble-forecast, tumble-sweep, tumble-safety-area (no ROS), and the
bag tools tumble-flightgen, tumble-replay and tumble-record; :mod:`.common` is the plumbing
they share (argparse errors, numeric flags, parameter flags, exit statuses)."""
