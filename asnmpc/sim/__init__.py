"""Simulation layer: disturbances, the closed loop and its metrics."""

from asnmpc.sim.disturbance import NoiseProcess, SigmaRanges
from asnmpc.sim.metrics import SUMMARY_KEYS, summarize
from asnmpc.sim.simulator import ClosedLoop, SimResult, SimSettings, initial_state

__all__ = ["NoiseProcess", "SigmaRanges", "SUMMARY_KEYS", "summarize", "ClosedLoop", "SimResult", "SimSettings", "initial_state"]
