"""estimator process package."""
