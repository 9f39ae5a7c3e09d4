"""The kernel's output rows are in the column order of ``signals`` (the one table of signal names)."""

from __future__ import annotations

from damadics_bench.signals import ALL_COLUMNS, LOOP_COLUMNS
from damadics_bench.simulate import kernel as K

#: each kernel output index and the column it fills
KERNEL_COLUMNS = {
    "OUT_CV": "CV", "OUT_P1": "P1", "OUT_P2": "P2", "OUT_T1": "T1", "OUT_X": "X", "OUT_F": "F",
    "OUT_FAULT_ID": "fault_id", "OUT_FAULT_STRENGTH": "fault_strength", "OUT_X_M": "true_X_m",
    "OUT_F_T_H": "true_F_t_per_h", "OUT_FV_T_H": "true_Fv_t_per_h", "OUT_FBYPASS": "true_Fbypass_m3_per_h",
    "OUT_PS": "true_Ps_Pa", "OUT_PZ": "true_Pz_Pa", "OUT_CVI": "true_CVI", "OUT_SP": "true_SP",
    "OUT_P1F": "true_P1_Pa", "OUT_P2F": "true_P2_Pa", "OUT_T1F": "true_T1_degC", "OUT_MASS": "true_air_mass_kg",
    "OUT_VOLUME": "true_Vchamber_m3", "OUT_LEVEL": "true_level_m", "OUT_LEVEL_SP": "true_level_sp_m",
}


def test_kernel_output_order_is_the_signal_table():
    columns = (ALL_COLUMNS + LOOP_COLUMNS)[1:]  # the kernel writes no time column
    assert sorted(n for n in dir(K) if n.startswith("OUT_")) == sorted(KERNEL_COLUMNS)
    assert {columns[getattr(K, name)] for name in KERNEL_COLUMNS} == set(columns)
    for name, column in KERNEL_COLUMNS.items():
        assert columns[getattr(K, name)] == column, name
    assert K.N_OUT == len(columns)
