"""The pose filter: wheel odometry and the estimator's answers fused over time (an EKF), used by
the bridge and the sim alike. May import scenes and the estimator's root modules."""
