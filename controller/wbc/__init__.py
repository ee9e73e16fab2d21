"""Whole-body inverse-dynamics QP (pinocchio + proxsuite)."""
