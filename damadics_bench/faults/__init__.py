"""The fault catalogue (data) and the fault-strength profile (FGen)."""

from .catalogue import FAULTS, GROUPS, N_FAULTS, Fault, get_fault, step1_mode

__all__ = ["FAULTS", "GROUPS", "N_FAULTS", "Fault", "get_fault", "step1_mode"]
