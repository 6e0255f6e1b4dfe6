"""The Python sim: SimTwo's robot driven in PyBullet with SimTwo's motor model and control loop.

Physics (`physics`, `motor`), SimTwo's script API (`simtwo_api`), the sim itself
(`simulator`), its camera published as SimTwo's (`camera_publisher`), routes and their
follower (`route`), the closed loop localized by an estimator (`closed_loop`), a run's report
(`report`), and the ``sim`` and ``demo`` commands.
May import scenes, estimator and bridge (the sim is a client of the bridge); never pascal.
"""
