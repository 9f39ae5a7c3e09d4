"""Deriving PID, CID, FFID and the fault vector from indicated elementary diagnoses (spec §1.2)."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.errors import ScoreError
from damadics_bench.faults import FAULTS
from damadics_bench.score import declared_diagnosis, derive_isolation_signals, elementary_partition

# BD's glossary example: DGN0 = {OK, f1..f5}, DGN1 = {f6, f7, f8}, DGN2 = {f9, f10, f11}, DGN3 = {f12..f19}.
BD = {
    "DGN0": {"OK", "f1", "f2", "f3", "f4", "f5"},
    "DGN1": {"f6", "f7", "f8"},
    "DGN2": {"f9", "f10", "f11"},
    "DGN3": {f"f{i}" for i in range(12, 20)},
}


def flags(*bits):
    return np.array(bits, dtype=bool)


def test_signals_follow_the_spec_mapping():
    indicated = {
        "DGN0": flags(1, 0, 0, 0, 1),
        "DGN1": flags(0, 1, 1, 0, 0),
        "DGN2": flags(0, 0, 1, 1, 0),
        "DGN3": flags(0, 0, 1, 0, 0),
    }
    sig = derive_isolation_signals(BD, indicated, "f10")  # primary = DGN2
    assert sig.pid.tolist() == [False, False, True, True, False]
    assert sig.cid.tolist() == [0, 1, 2, 0, 0]  # DGN1 and DGN3; neither the primary nor DGN0
    assert sig.ffid.tolist() == [True, False, False, False, True]
    members = [{FAULTS[j].id for j in np.flatnonzero(row)} for row in sig.fault_vector]
    assert members[0] == {"f1", "f2", "f3", "f4", "f5"}
    assert members[1] == {"f6", "f7", "f8"}
    assert members[2] == BD["DGN1"] | BD["DGN2"] | BD["DGN3"]
    assert sig.fault_vector.shape == (5, 19)


def test_unlisted_faults_join_the_fault_free_diagnosis():
    partition = elementary_partition({"A": {"f13"}, "B": {"f1", "f2"}})
    assert partition["A"] == {"f13"}
    assert partition["DGN0"] == {f.id for f in FAULTS} - {"f1", "f2", "f13"}


def test_an_undetectable_true_fault_makes_dgn0_the_primary_diagnosis():
    # f3 is in DGN0, so indicating DGN0 is indicating the primary diagnosis; it is not complementary.
    sig = derive_isolation_signals(BD, {"DGN0": flags(1, 1), "DGN1": flags(0, 1)}, "f3")
    assert sig.pid.tolist() == [True, True]
    assert sig.cid.tolist() == [0, 1]


def test_fault_free_run_has_no_primary_diagnosis():
    sig = derive_isolation_signals(BD, {"DGN0": flags(1, 0), "DGN2": flags(0, 1)}, None)
    assert not sig.pid.any()
    assert sig.cid.tolist() == [0, 1]


def test_analogue_flags_are_thresholded_at_one_half():
    sig = derive_isolation_signals(BD, {"DGN2": np.array([0.49, 0.5, 1.0])}, "f9")
    assert sig.pid.tolist() == [False, True, True]


def test_fault_ids_are_case_insensitive():
    assert elementary_partition({"A": {"F13"}})["A"] == {"f13"}


@pytest.mark.parametrize(
    ("diagnoses", "indicated", "true_fault", "message"),
    [
        ({"A": {"f20"}}, {"A": flags(1)}, "f1", "diagnosis 'A' lists unknown fault 'f20'"),
        ({"A": {"f1"}, "B": {"f1"}}, {"A": flags(1)}, "f1", "fault f1 is in both diagnoses 'A' and 'B'"),
        ({"A": "f1"}, {"A": flags(1)}, "f1", "must be a set of fault ids"),
        ({"A": {"f1"}}, {"Z": flags(1)}, "f1", "indicated diagnosis 'Z' is not declared"),
        ({"A": {"f1"}}, {"A": flags(1, 0), "DGN0": flags(1)}, "f1", "has 1 samples but the other columns have 2"),
        ({"A": {"f1"}}, {}, "f1", "holds no diagnosis column"),
        ({"A": {"f1"}}, {"A": flags(1)}, "f99", "unknown true fault 'f99'"),
    ],
)
def test_inconsistent_inputs_raise_score_error(diagnoses, indicated, true_fault, message):
    with pytest.raises(ScoreError, match=message):
        derive_isolation_signals(diagnoses, indicated, true_fault)


class TestDeclaredDiagnosis:
    t = np.arange(5.0)

    def test_single_diagnosis_at_the_last_sample_before_t_hor(self):
        # t_hor = 4 s: the declaration is read at t = 3 s, so the change at t = 4 s is out of interest.
        ind = {"DGN0": flags(1, 1, 0, 0, 1), "DGN2": flags(0, 0, 1, 1, 0)}
        assert declared_diagnosis(self.t, ind, t_hor_s=4.0) == "DGN2"

    def test_fault_free_diagnosis_alone_reads_ok(self):
        assert declared_diagnosis(self.t, {"DGN0": flags(0, 0, 0, 0, 1)}, t_hor_s=10.0) == "OK"

    @pytest.mark.parametrize("last", [(0, 0), (1, 1)], ids=["nothing", "two"])
    def test_nothing_or_several_read_unknown(self, last):
        ind = {"DGN0": flags(0, 0, 0, 0, last[0]), "DGN1": flags(0, 0, 0, 0, last[1])}
        assert declared_diagnosis(self.t, ind, t_hor_s=10.0) == "unknown"

    def test_errors(self):
        with pytest.raises(ScoreError, match="no sample lies before t_hor_s = -1"):
            declared_diagnosis(self.t, {"A": flags(1, 1, 1, 1, 1)}, t_hor_s=-1.0)
        with pytest.raises(ScoreError, match=r"indicated\['A'\] has shape \(2,\)"):
            declared_diagnosis(self.t, {"A": flags(1, 1)}, t_hor_s=10.0)
