"""The domain's plain types and checks, NumPy only: errors, size distributions,
placement, the walls as planes."""
