"""Linear motion models: point velocity (eqs. 3-6) and pixel Jacobian (eq. 8)."""
