"""Model loading: overrides and one-line errors for bad model files and bad overrides."""

import pytest

from pantilt_mj.errors import ModelError
from pantilt_mj.plant.model import load_model, read_params


def test_body_overrides_move_geometry():
    m = load_model(overrides={"l1": 0.5, "l2": 0.4, "m2": 1.0})
    p = read_params(m)
    assert (p.l1, p.l2, p.m2) == pytest.approx((0.5, 0.4, 1.0))
    assert m.geom("turntable").size[0] == pytest.approx(0.5)


@pytest.mark.parametrize(
    "overrides, needle",
    [
        ({"mass": 1.0}, "plant.mass: unknown plant parameter"),
        ({"J": {"roll": 1.0}}, "plant.J.roll: unknown joint"),
        ({"J": [1.0]}, "plant.J: must be 2 numbers"),
        ({"Fs": [1.0, -1.0]}, "plant.Fs[1]: must be finite and non-negative"),
        ({"m1": 0.0}, "plant.m1: must be positive"),
        ({"torque_limit": [0.0, 1.0]}, "plant.torque_limit.pan: must be positive"),
        ({"Fv": {"pan": "a lot"}}, "plant.Fv.pan: must be a number"),
    ],
)
def test_bad_overrides(overrides, needle):
    with pytest.raises(ModelError) as ei:
        load_model(overrides=overrides)
    assert needle in str(ei.value) and "\n" not in str(ei.value)


def test_missing_and_malformed_model(tmp_path):
    with pytest.raises(ModelError, match="model file not found"):
        load_model(tmp_path / "nope.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="cannot parse MJCF") as ei:
        load_model(bad)
    assert "\n" not in str(ei.value)
    other = tmp_path / "other.xml"
    other.write_text('<mujoco><worldbody><body name="b"><joint name="pan"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="no joint named 'tilt'"):
        load_model(other)
