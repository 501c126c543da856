"""The SNMPC's solver: generated trajectory/sensitivity code, condensing and the QP (real-time iteration)."""
