"""Stability at the extremes, the perversion rows (coilbench.studies.stability.perversion_points), at CI size.

Pass criteria: the points run here are 'stable' (run ok, and coilbench.studies.stability.perversion_invariants hold:
first-integral drift <= 1e-6, ends within 1e-6 of the helices, F3(0) and the lab force equal to T within
1e-6 T_c, total twist <= 1e-8, axial advance tau/lambda within 1e-4, every metric finite) or, for the points
labelled 'must be refused', 'refused' before any work with a message naming the key, the limit and the value.
Only the cheap rows run here (about 35 s CPU): the refusals, 0.5 T_c, the 1e-2 T_c phantom rod (self-contact
flagged) and the 1e-2 T_c thin rod (contact on, admitted: T_min = 4.5e-4 T_c; at S_factor = 10 it was WRONG, see
coilbench.studies.stability.perversion_points). The near-onset rows ((1 - 1e-4) T_c: 10-15 s CPU each, 70-90 s before continuation.STEP_NODE_GROWTH) and 1e-3 T_c
(45-70 s CPU each) are `coilbench stability --backend perversion [--full]`; the A = 2 rows that failed there
are covered by tests/test_perversion_family.py::test_family_for_A_2_gets_past_the_old_twist_bound.
"""
import pytest

from coilbench.studies import stability as S


THIN = "T = 0.01 T_c, thin rod (D kappa_hat = 0.005, contact on)"
CHEAP = ("T = 0.01 T_c, phantom rod (D kappa_hat = 1, contact off)", "T = 0.5 T_c, phantom rod (D kappa_hat = 1, contact off)",
         THIN,
         "T = 0.001 T_c, D kappa_hat = 1, contact on (must be refused: self-contact)",
         "T = 0.0001 T_c, phantom rod (must be refused: mesh)")


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    out = tmp_path_factory.mktemp("stab_pv")
    pts = [p for p in S.perversion_points() if p.label in CHEAP]
    assert len(pts) == len(CHEAP)
    return {o.point.label: o for o in S.run_matrix(pts, out)}


def test_every_point_is_stable_or_refused(outcomes):
    bad = {k: (o.verdict, o.detail) for k, o in outcomes.items() if o.verdict not in ("stable", "refused")}
    assert not bad, bad
    for k, o in outcomes.items():
        assert (o.verdict == "refused") == ("must be refused" in k), (k, o.verdict, o.detail)


def test_refusals_say_why_and_what_to_change(outcomes):
    sc = outcomes["T = 0.001 T_c, D kappa_hat = 1, contact on (must be refused: self-contact)"]
    assert "perversion.tension_fraction: must be above the self-contact limit T_min = 0.0912724 T_c" in sc.detail
    assert "set perversion.contact_limit = false" in sc.detail and "got 0.001" in sc.detail
    mesh = outcomes["T = 0.0001 T_c, phantom rod (must be refused: mesh)"]
    assert "perversion.max_nodes: must be at least the about" in mesh.detail
    assert "raise perversion.max_nodes" in mesh.detail and "got 200000" in mesh.detail


def test_low_tension_solved_and_self_contact_flagged(outcomes):
    ph = outcomes["T = 0.01 T_c, phantom rod (D kappa_hat = 1, contact off)"]
    assert ph.verdict == "stable" and ph.metrics["T_over_Tc"] == pytest.approx(1e-2, rel=1e-10)
    assert ph.metrics["self_contact"] is True and "SELF-CONTACT" in ph.detail
    assert ph.metrics["self_contact_T_min"] == pytest.approx(0.0912724 * ph.metrics["T_c"], rel=1e-5)
    mid = outcomes["T = 0.5 T_c, phantom rod (D kappa_hat = 1, contact off)"]
    assert mid.verdict == "stable" and mid.metrics["self_contact"] is False


def test_thin_rod_admitted_with_contact_on(outcomes):
    th = outcomes[THIN]
    assert th.verdict == "stable", th.detail
    assert th.metrics["T_over_Tc"] == pytest.approx(1e-2, rel=1e-10)
    assert th.metrics["D_kappa_hat"] == pytest.approx(0.005, rel=1e-12)
    assert th.metrics["self_contact"] is False and "SELF-CONTACT" not in th.detail
    assert th.metrics["self_contact_T_min"] == pytest.approx(4.5e-4 * th.metrics["T_c"], rel=0.02)


def test_invariant_checks_can_fail():
    good = {"T_c": 2.0, "invariant_drift": 1e-12, "end_error": 1e-10, "F3_centre_error": 1e-9, "lab_force_error": 1e-9,
            "total_twist": 1e-15, "axial_advance_error": 1e-7}
    assert S.perversion_invariants(good) == []
    assert S.perversion_invariants({**good, "end_error": 2e-6}) == ["end_error = 2e-06 > 1e-06"]
    assert S.perversion_invariants({**good, "F3_centre_error": 3e-6}) == ["F3_centre_error = 3e-06 > 1e-06 T_c"]
    assert S.perversion_invariants({**good, "invariant_drift": float("nan")})[0].startswith(
        "perversion metric invariant_drift missing or not finite")
    assert len(S.perversion_invariants({})) == 6
