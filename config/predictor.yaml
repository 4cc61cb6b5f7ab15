# Default parameters of the tumble_ros predictor node (and of tumble-forecast).
# Vehicle and initial data: the paper's Ariane 5 (Tables 1-2). Units are SI unless
# the name says otherwise (_deg); every parameter is described, with its range, in
# tumble_ros/parameters.py and in the README.
predictor:
  ros__parameters:
    world_frame: map
    body_frame: base_link
    origin:
      # Guiana Space Centre, ELA-3 (approximate); heights are above the WGS-84 ellipsoid
      latitude_deg: 5.2394
      longitude_deg: -52.7685
      altitude_m: 0.0
    ground_altitude_m: 0.0
    vehicle:
      mass_kg: 780000.0
      radius_m: 2.7
      length_m: 50.5
      cp_offset_m: -1.5
      cl_alpha: 0.0955
      cd0: 0.05
      k_induced: 1.24
      reference_area_m2: 0.0
      radius_of_gyration_m: 0.0
      aero_table: ""
    model:
      kind: exact
      root: physical
      wake: abs
      earth: auto
      gravity_m_s2: 9.80665
      max_fall_time_s: 900.0
      rtol: 1.0e-7
      max_step_s: 0.0
    ensemble:
      size: 256
      seed: 0
      # Dispersions of the debris ensemble (the uncertainty categories of 14 CFR
      # 450.121(c)); engineering defaults, to be set from the vehicle's own data.
      position_sigma_m: 20.0        # navigation/tracking error of the state, per axis
      velocity_sigma_m_s: 1.0
      state_covariance: auto        # the tracker's covariance when the state carries one
      alpha0_spread_deg: 180.0      # attitude at breakup unknown: the full circle
      rate_sigma_deg_s: 5.0
      mass_sigma: 0.1               # log-normal sigmas of the factors below
      drag_sigma: 0.2
      lift_sigma: 0.3
      moment_sigma: 0.3
      density_sigma: 0.1
      # classes of the breakup's pieces, each with its breakup velocity (docs/risk.md);
      # "" = the intact vehicle
      debris_catalogue: debris_catalogue.csv
      wind_sigma_m_s: 0.0           # per component, when the wind profile has no sigma columns
    wind:
      profile_csv: ""
    iip:
      rate_hz: 10.0
    footprint:
      rate_hz: 2.0
      window_s: 10.0
      margin_m: 0.0
      containment: 0.997
      confidence: 0.95
      ensemble_size: 2000           # >= 1997 for (0.997, 0.95): 1 nominal, 998 train, 998 calibrate
      lead_s: 2.0
      hull: convex
      concave_ratio: 0.3
      rtol: 1.0e-5                  # the footprint ensemble's integration (docs/footprint.md)
    state:
      max_age_s: 1.0
      source: pose_twist            # pose_twist | odometry | gnss
    console:
      port: 8765
      host: 127.0.0.1
    limits:
      geojson: ""                   # keep-out areas and corridors (e.g. synthetic_limits.geojson)
      horizon_s: 60.0
      warning_s: 10.0
    risk:
      population_geojson: ""        # e.g. synthetic_population.geojson
      limit: 1.0e-2                 # conditional expected casualties, 14 CFR 450.101(c)
    # The node's life cycle and its audit trail (not used by the command-line tools).
    autostart: true                # configure and activate at start-up
    audit:
      path: auto                   # <ROS log directory>/tumble_ros/audit.jsonl; "" = no file
      max_bytes: 100000000
      keep: 10
    debug:
      inject_fault: none           # tests only (docs/node.md)
