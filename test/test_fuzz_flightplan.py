"""Property-based fuzzing of the flight-plan parser, validator and preprocessing (interfaces.md §1).

Properties, on structure-aware generated plans (test/plan_strategies.py) and on arbitrary text:
* nothing raises, and no message is the validator's "internal error" catch-all;
* an invalid plan has at least one message, every message names its place (``waypoint 3: segment.speed: ...``,
  ``limits.max_jerk: ...``, ``plan: ...``), and a mutation that must break the plan is reported at its place;
* a valid plan survives load/save exactly (YAML and JSON: same values, same int/float types, same signs of zero);
* preprocessing is idempotent: the plan rewritten with its preprocessed values (clamped speeds, reduced radii, hold
  legs on their start) preprocesses to the same values.
Seeded (derandomized) in the suite; `scripts/chaos fuzz N` runs the same properties with N examples each.
"""
from __future__ import annotations

import copy
import json
import math
import os
import re

import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from conftest import FAST_TIER, ROOT
from plan_strategies import mutations, valid_plans

from cinecopter_ros.flightplan.api import load, parse_and_validate, save, validate_data
from cinecopter_ros.flightplan.textio import parse_text

# The suite's profile is deterministic and small; `scripts/chaos fuzz` selects "chaos" with more examples.
_EXAMPLES = int(os.environ.get("CINECOPTER_FUZZ_EXAMPLES", "0"))
settings.register_profile("suite", derandomize=True, deadline=None, print_blob=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
settings.register_profile("chaos", parent=settings.get_profile("suite"), derandomize=False,
                          max_examples=max(_EXAMPLES, 1))
settings.load_profile(os.environ.get("CINECOPTER_HYPOTHESIS_PROFILE", "suite"))


def examples(n: int) -> int:
    """The suite's example count, the chaos run's, or the fast tier's: an eighth of the suite's (at least 10, at
    most the suite's own), the same seeds first."""
    return _EXAMPLES or (min(n, max(10, n // 8)) if FAST_TIER else n)


#: Where a message may point: a waypoint (with a field path), a top-level field path, or the plan as a whole.
PLACE_RE = re.compile(r"^(waypoint \d+(: [^\s:][^:]*)?|[^\s:]+|'[^']*'|\"[^\"]*\"): \S")


def check_messages(result) -> None:
    for message in result.errors + result.warnings:
        assert "internal error" not in message, message
        assert PLACE_RE.match(message), f"message without a place: {message!r}"
    if not result.valid:
        assert result.errors and result.plan is None and result.prepared is None
    else:
        assert result.plan is not None and result.prepared is not None


def canonical(data) -> str:
    """Exact comparison of plain data: ints and floats differ, -0.0 differs from 0.0, every float bit counts."""
    return json.dumps(data, sort_keys=True, allow_nan=True)  # key order is the contract's on save


def texts_of(doc) -> list[tuple[str, str]]:
    """The document as YAML and JSON text (NaN and Inf written as YAML .nan/.inf and JSON NaN/Infinity)."""
    out = [("yaml", yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))]
    try:
        out.append(("json", json.dumps(doc, allow_nan=True)))
    except (ValueError, RecursionError):
        pass
    return out


# -------------------------------------------------------------------------------------------------- valid
@settings(max_examples=examples(100))
@given(valid_plans(), st.sampled_from(("yaml", "json")), st.sampled_from(("yaml", "json")))
def test_fuzz_valid_plans_are_accepted_and_round_trip_exactly(doc, in_fmt, out_fmt):
    text = dict(texts_of(doc))[in_fmt]
    result = parse_and_validate(text)
    check_messages(result)
    assert result.valid, (in_fmt, result.errors)
    assert canonical(result.plan.to_dict()) == canonical(doc)
    saved = save(result.plan, out_fmt)
    again = load(saved)
    assert again == result.plan
    assert canonical(again.to_dict()) == canonical(doc)
    assert save(again, out_fmt) == saved


def rewritten_with_preprocessed_values(doc: dict, prepared) -> dict:
    """The plan document carrying what preprocessing chose: speeds ν_i, sphere radii, hold legs' positions."""
    out = copy.deepcopy(doc)
    for i, (wp, pw) in enumerate(zip(out["waypoints"], prepared.waypoints)):
        wp["position"] = [float(v) for v in pw.position]
        if wp["type"] == "sphere":
            wp["radius"] = float(pw.radius)
        if i > 0:
            leg = prepared.legs[i - 1]
            if leg.hold > 0:
                wp["segment"]["hold"] = float(leg.hold)
            else:
                wp["segment"]["speed"] = float(leg.speed)
    return out


def prepared_values(prepared) -> list:
    return ([(w.type, w.radius, tuple(float(v) for v in w.position)) for w in prepared.waypoints]
            + [(leg.speed, leg.corridor_radius, leg.hold) for leg in prepared.legs] + [prepared.limits])


@settings(max_examples=examples(100))
@given(valid_plans())
def test_fuzz_preprocessing_is_idempotent(doc):
    first = validate_data(doc)
    assert first.valid, first.errors
    again = validate_data(rewritten_with_preprocessed_values(doc, first.prepared))
    check_messages(again)
    assert again.valid, again.errors
    assert prepared_values(again.prepared) == prepared_values(first.prepared)
    # a second pass changes nothing: no radius, hold, position or envelope change is reported again
    assert not [w for w in again.warnings if "reduced" in w or "lengthened" in w or "moved" in w
                or "flight envelope" in w], again.warnings
    for w in first.prepared.waypoints + first.prepared.legs:
        assert all(math.isfinite(float(v)) for v in vars(w).values() if isinstance(v, (int, float)))


# ------------------------------------------------------------------------------------------------ mutated
@st.composite
def mutated_plans(draw):
    return draw(mutations(draw(valid_plans(max_waypoints=5))))


@settings(max_examples=examples(800))
@given(mutated_plans(), st.sampled_from(("data", "yaml", "json")))
def test_fuzz_mutated_plans_never_raise_and_name_the_place(case, form):
    kind, place, doc = case
    results = [validate_data(doc)]
    # texts of 5000-deep and 500-waypoint documents: fuzzed once each below (their dump is what costs)
    texts = dict(texts_of(doc)) if kind not in ("deep_nesting", "huge_waypoints") else {}
    if form in texts:
        results.append(parse_and_validate(texts[form]))
    for result in results:
        check_messages(result)
        if place is not None:
            assert not result.valid, (kind, place)
            assert any(m.startswith(place) for m in result.errors), (kind, place, result.errors)
    assert len({r.valid for r in results}) == 1, (kind, [r.errors for r in results])


@settings(max_examples=examples(100))
@given(valid_plans(max_waypoints=5), st.data())
def test_fuzz_duplicate_keys_are_named(doc, data):
    """A key written twice in the text (JSON here: YAML's block mappings are built by the same constructor)."""
    containers = [(doc, "")] + [(wp, f"waypoint {i}: ") for i, wp in enumerate(doc["waypoints"])]
    containers += [(wp["segment"], f"waypoint {i}: segment.") for i, wp in enumerate(doc["waypoints"])
                   if "segment" in wp]
    container, prefix = data.draw(st.sampled_from(containers))
    key = data.draw(st.sampled_from(sorted(container)))
    doc = copy.deepcopy(doc)
    target = doc if container is containers[0][0] else None
    # find the same container in the copy by its place
    if prefix.startswith("waypoint"):
        i = int(prefix.split()[1].rstrip(":"))
        target = doc["waypoints"][i]["segment"] if "segment." in prefix else doc["waypoints"][i]
    items = list(target.items())
    target.clear()
    for k, v in items:
        if k == key:
            target["\x00dup"] = v
        target[k] = v
    text = json.dumps(doc).replace('"\\u0000dup"', json.dumps(key))
    result = parse_and_validate(text)
    check_messages(result)
    assert not result.valid
    assert f"{prefix}{key}: duplicate key" in result.errors, result.errors


# ----------------------------------------------------------------------------------------------- any text
def nested_text(depth: int, opener: str, closer: str) -> str:
    return "format: x\nname: " + opener * depth + "1" + closer * depth + "\n"


@settings(max_examples=examples(400))
@given(st.one_of(
    st.text(max_size=300),
    st.binary(max_size=300),
    st.text(alphabet="{}[]:,-\"' \n\t&*!|>#%@`?\\0123456789.eE+naNIfy", max_size=200),
    st.builds(nested_text, st.integers(1, 20000), st.sampled_from("[{"), st.sampled_from("]}")),
    st.builds(lambda d: "[" * d + "]" * d, st.integers(1, 100_000)),
    valid_plans(max_waypoints=4).flatmap(lambda d: st.builds(
        lambda fmt, cut: texts_of(d)[min(fmt, len(texts_of(d)) - 1)][1][:cut], st.integers(0, 1), st.integers(0, 4000))),
))
def test_fuzz_any_text_never_raises(text):
    data, errors = parse_text(text)
    assert data is None or not errors
    result = parse_and_validate(text)
    check_messages(result)


def test_fuzz_size_limit_is_checked_before_parsing():
    huge = "format: cinecopter/flight-plan/v1\nname: big\n# " + "x" * (1024 * 1024) + "\nwaypoints: []\n"
    for text in (huge, huge.encode()):
        result = parse_and_validate(text)
        assert result.errors and result.errors[0].startswith("plan: file is "), result.errors


def test_fuzz_huge_and_deep_texts_are_refused_at_their_place():
    doc = yaml.safe_load((ROOT / "config" / "plans" / "example1.yaml").read_text())
    doc["waypoints"] += [copy.deepcopy(doc["waypoints"][-1]) for _ in range(500)]
    for _, text in texts_of(doc):
        result = parse_and_validate(text)
        check_messages(result)
        assert result.errors == ["waypoints: 504 waypoints, more than the limit of 500 (N+1); waypoints not "
                                 "checked further"]
    for text in (nested_text(5000, "[", "]"), nested_text(5000, "{", "}"), "[" * 100_000 + "]" * 100_000):
        result = parse_and_validate(text)
        check_messages(result)
        assert not result.valid


# --------------------------------------------------------------------------- regressions found by the fuzz
@pytest.mark.parametrize("key", [" ", "", "speed ", "a.b", "\u00fcber", 7, None])
def test_unknown_blank_or_odd_key_is_quoted_in_its_place(key):
    """Found by the fuzz: an unknown key " " gave the message " : unknown key ...", whose place is invisible."""
    doc = yaml.safe_load((ROOT / "config" / "plans" / "example1.yaml").read_text())
    doc[key] = 1
    doc["waypoints"][1]["segment"][key] = 1
    result = validate_data(doc)
    check_messages(result)
    assert f"{key!r}: unknown key" in " ".join(result.errors), result.errors
    assert any(m.startswith(f"waypoint 1: segment.{key!r}: unknown key") for m in result.errors), result.errors


def test_deep_yaml_nesting_is_refused_before_the_python_parser():
    """Found by the fuzz: 20 000 nested brackets (40 KB) held PyYAML's scanner for seconds before its recursion
    error; the libyaml pre-pass refuses anything nested deeper than 32 levels (a plan nests 8)."""
    for text in (nested_text(33, "[", "]"), nested_text(20000, "{", "}"),
                 "".join("  " * i + f"k{i}:\n" for i in range(40)) + "  " * 40 + "1\n", "- " * 40 + "1\n"):
        assert parse_and_validate(text).errors == ["plan: malformed YAML: nesting deeper than 32 levels"]
    assert "name: must match [A-Za-z0-9_.-]{1,64}, got a list" in parse_and_validate(nested_text(30, "[", "]")).errors


def test_speed_after_a_moved_hold_leg_is_capped_on_the_flown_leg():
    """Found by the fuzz (idempotence): the leg after a hold leg whose end is moved onto its start got its camera
    speed cap from the unmoved length; the planner flies the moved one, so a shorter leg beat its ramp's duration."""
    doc = {"format": "cinecopter/flight-plan/v1", "name": "moved", "waypoints": [
        {"position": [0, 0, 2], "type": "stop"},
        {"position": [0.04, 0, 2], "type": "stop", "segment": {"hold": 1}},
        {"position": [1.0, 0, 2], "type": "stop",
         "segment": {"speed": 5, "corridor_radius": 1, "camera": {"yaw": {"ramp": {"target": 40}}}}}]}
    result = validate_data(doc)
    assert result.valid, result.errors
    flown = math.dist(result.prepared.waypoints[1].position, result.prepared.waypoints[2].position)
    assert flown == 1.0  # the hold leg's end sits on waypoint 0
    # a 40 deg ramp at the 20 deg/s camera rate needs 2 s: nu = flown length / 2 s
    assert result.prepared.legs[1].speed == pytest.approx(flown / 2.0, rel=1e-9)
