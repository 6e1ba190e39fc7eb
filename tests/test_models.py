"""Hand models by name (example-robot-data) and `powergrasp models`."""

import json

import pytest

from powergrasp.errors import InputError
from powergrasp.loading import load_hand
from powergrasp.models import hand_models, resolve_hand



def test_name_resolves_to_the_allegro_urdf():
    p = resolve_hand("allegro_right_hand")
    assert p.name == "allegro_right_hand.urdf" and p.is_file()
    hand = load_hand("allegro_right_hand")
    assert len(hand.joints) == 16 and "palm_link" in hand.links


def test_unknown_name_suggests_the_closest():
    with pytest.raises(InputError) as e:
        resolve_hand("allegro_rigth_hand")
    assert "allegro_right_hand" in str(e.value) and e.value.field == "HAND"


def test_hand_models_are_hands():
    models = {m.name: m for m in hand_models()}
    assert models["allegro_right_hand"].standalone
    assert models["allegro_right_hand"].hand_roots[0] == ("palm_link", 16)
    assert models["panda"].hand_roots == (("panda_hand", 2),) and not models["panda"].standalone
    assert "ur5_robot" not in models and "solo12" not in models  # arms and legged robots without a hand


def test_models_command_json(cli):
    r = cli("models", "--json")
    assert r.code == 0
    names = [m["name"] for m in json.loads(r.out)["models"]]
    assert "allegro_right_hand" in names and "allegro_left_hand" in names


def test_analyze_by_model_name_without_setup(cli, tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text("contacts:\n  - {link: link_3.0_tip, point: [0, 0, 0.012], normal: [0, 0, -1]}\n")
    r = cli("analyze", "allegro_right_hand", y, "--json")
    assert r.code == 0, r.err
    assert "mesh" not in r.err  # every package:// mesh resolves
    assert json.loads(r.out)["m"] == 16
