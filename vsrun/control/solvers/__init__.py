"""Solvers of the control step: ``blended`` (eq. 24 in blended form) and ``qp`` (a barrier QP, daqp)."""
