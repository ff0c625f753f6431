"""Every model option has a readable label and the unit its description names (GET /api/options)."""

from heli_core.options import OPTION_LABELS, OPTION_SPECS


def test_every_option_has_a_label_of_its_own():
    names = [spec.name for spec in OPTION_SPECS]
    assert set(OPTION_LABELS) == set(names), "a label for every option, none for an option that is gone"
    labels = [spec.label for spec in OPTION_SPECS]
    assert len(set(labels)) == len(labels)
    assert all(label != name and "_" not in label for label, name in zip(labels, names))


def test_the_unit_is_the_bracketed_start_of_the_description():
    for spec in OPTION_SPECS:
        d = spec.to_dict()
        assert d["label"] == spec.label and d["unit"] == spec.unit
        if spec.description.startswith("["):
            assert spec.unit and spec.description.startswith(f"[{spec.unit}]")
        else:
            assert spec.unit == ""
