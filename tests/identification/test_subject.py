"""Subject data (subject.json) and the inertia prior."""

import json

import pytest

from backend.identification.subject import TABLE2_SUBJECT, SubjectError, load_subject, subject_from_dict


def test_subject_validation(tmp_path):
    good = {"thigh_length_m": 0.45, "shank_length_m": 0.45, "foot_length_m": 0.15, "thigh_mass_kg": 10, "shank_mass_kg": 4, "foot_mass_kg": 1.5}
    s = subject_from_dict({**good, "thigh_com_ratio": 0.43})
    assert s.geometry.thigh_com_ratio == 0.43 and s.prior.rel_std == 0.5
    s = subject_from_dict({**good, "thigh_inertia_kg_m2": 0.15, "shank_inertia_kg_m2": 0.05, "foot_inertia_kg_m2": 0.005})
    assert s.prior.inertia_kg_m2 == (0.15, 0.05, 0.005) and s.prior.rel_std == 0.3
    for bad, message in (
        ({k: v for k, v in good.items() if k != "foot_mass_kg"}, "missing foot_mass_kg"),
        ({**good, "shank_mass_kg": -1}, "shank_mass_kg must be positive"),
        ({**good, "thigh_com_ratio": 1.5}, "thigh_com_ratio"),
        ({**good, "colour": "red"}, "unknown field"),
        ({**good, "thigh_inertia_kg_m2": 0.1}, "give all of"),
        ({**good, "foot_length_m": "long"}, "foot_length_m must be a finite number"),
    ):
        with pytest.raises(SubjectError, match=message):
            subject_from_dict(bad)
    path = tmp_path / "subject.json"
    path.write_text(json.dumps(TABLE2_SUBJECT.to_dict()))
    assert load_subject(path) == TABLE2_SUBJECT
    path.write_text("{not json")
    with pytest.raises(SubjectError, match="not valid JSON"):
        load_subject(path)
