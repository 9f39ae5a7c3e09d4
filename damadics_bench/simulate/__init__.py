"""Simulation: the RK4 kernel (numba), noise, the run driver and its result."""

from .driver import FaultEvent, SimulationResult, run, simulate

__all__ = ["FaultEvent", "SimulationResult", "run", "simulate"]
