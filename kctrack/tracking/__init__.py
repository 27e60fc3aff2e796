"""Estimators: association, the linear and iterative trackers, QP, robust loss, covariance."""
