"""Simulation: the RK4 kernel (numba), noise, the run driver and its result."""

from .driver import SimulationResult, run, simulate

__all__ = ["SimulationResult", "run", "simulate"]
