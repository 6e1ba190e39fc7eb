"""Fuzz the contacts-file loader: any document gives a valid grasp or an InputError (exit 2), nothing else."""

import copy

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from powergrasp.errors import InputError
from powergrasp.hand import Hand
from powergrasp.loading import LoadedGrasp, build_grasp
from powergrasp.spec import parse_spec

from conftest import DATA, FIG1, FIG6

HANDS = {
    "fig6": (Hand.from_urdf(FIG6[0]), FIG6[1].read_text()),
    "fig1": (Hand.from_urdf(FIG1[0]), FIG1[1].read_text()),
    "pushers": (Hand.from_urdf(DATA / "pushers_mimic.urdf"), (DATA / "pushers.yaml").read_text()),
}
KEYS = ["configuration", "actuated", "root", "transmission", "object", "origin", "defaults", "contacts", "load",
        "name", "link", "point", "normal", "frame", "mu", "f_min", "f_max", "stiffness", "snap", "wrench", "force",
        "at", "moment", "matrix", "joints", "actuators", "palm", "joint1", "a1", "world", "shape", "size", "pose", "box"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(KEYS), st.text(max_size=5),
)
values = st.recursive(scalars, lambda ch: st.one_of(st.lists(ch, max_size=4), st.dictionaries(st.sampled_from(KEYS), ch, max_size=4)), max_leaves=12)


def check(hand, text):
    try:
        res = build_grasp(hand, parse_spec(text, "fuzz.yaml"))
    except InputError as exc:
        assert exc.exit_code == 2 and exc.one_line()
        return None
    assert isinstance(res, LoadedGrasp)
    return res


def mutate(doc, path, value):
    """Replace (or insert) the item at a random path of a nested document."""
    node = doc
    for k in path[:-1]:
        if isinstance(node, dict) and node:
            node = node[list(node)[k % len(node)]]
        elif isinstance(node, list) and node:
            node = node[k % len(node)]
    last = path[-1]
    if isinstance(node, dict):
        keys = list(node)
        if keys and last % 3:
            node[keys[last % len(keys)]] = value
        else:
            node[KEYS[last % len(KEYS)]] = value
    elif isinstance(node, list) and node:
        node[last % len(node)] = value
    return doc


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(sorted(HANDS)), st.lists(st.integers(0, 50), min_size=1, max_size=4), values)
def test_mutated_bundled_files(which, path, value):
    hand, text = HANDS[which]
    doc = mutate(copy.deepcopy(yaml.safe_load(text)), path, value)
    check(hand, yaml.safe_dump(doc))


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(sorted(HANDS)), st.integers(0, 2000), st.integers(0, 30), st.text(max_size=8))
def test_text_edits(which, at, cut, insert):
    hand, text = HANDS[which]
    at %= len(text)
    check(hand, text[:at] + insert + text[at + cut:])


@settings(max_examples=60, deadline=None)
@given(values)
def test_arbitrary_documents(doc):
    check(HANDS["fig6"][0], yaml.safe_dump(doc))


def test_bundled_files_load():
    for hand, text in HANDS.values():
        assert check(hand, text) is not None
