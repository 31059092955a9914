"""Bad input raises KersInputError (a ValueError) with the documented path, value and
allowed; never a crash. Where the CLI takes the same input, its message is the
reference: the CLI names the same field (as --option for an argument) and says the same
`allowed`."""

from __future__ import annotations

import json
import subprocess

import pytest

import kers_opt as ko
from conftest import REPO

CHARGE = ko.Problem.builtin("charge")
MTC = ko.Problem.builtin("min-time-charge")

CASES = [
    # (call, path, value, CLI arguments giving the same error or None)
    (lambda: CHARGE.with_set("scenario.cft_index", 9), "scenario.cft_index", "9",
     ["simulate", "charge", "--set", "scenario.cft_index=9"]),
    (lambda: CHARGE.with_set("params.mass_kg", -5), "params.mass_kg", "-5",
     ["simulate", "charge", "--set", "params.mass_kg=-5"]),
    (lambda: CHARGE.with_set("scenario.nonsense", 1), "scenario.nonsense", "",
     ["simulate", "charge", "--set", "scenario.nonsense=1"]),
    (lambda: CHARGE.with_set("controller", "p:五十"), "controller", "p:五十",
     ["simulate", "charge", "--set", "controller=p:五十"]),
    (lambda: CHARGE.with_set("scenario..gear", 1), "key", "scenario..gear=1", None),
    (lambda: ko.solve(MTC, cft=9), "cft", "9", ["solve", "min-time-charge", "--cft", "9"]),
    (lambda: ko.solve(MTC, gear="x"), "gear", "x", ["solve", "min-time-charge", "--gear", "x"]),
    (lambda: ko.solve(MTC, intervals=0), "intervals", "0",
     ["solve", "min-time-charge", "--intervals", "0"]),
    (lambda: ko.solve(MTC, intervals=-1), "intervals", "-1", None),
    (lambda: ko.solve("charge"), "objective", "null", ["solve", "charge"]),
    (lambda: ko.simulate(CHARGE, cft=8), "cft", "8", ["simulate", "charge", "--cft", "8"]),
    (lambda: ko.simulate(CHARGE, cft=-1), "cft", "-1", None),
    (lambda: ko.simulate(CHARGE, cft=True), "cft", "True", None),
    (lambda: ko.simulate("discharge", gear=2), "gear", "", ["simulate", "discharge", "--gear", "2"]),
    (lambda: ko.simulate(CHARGE, "q:5"), "controller", "q:5",
     ["simulate", "charge", "--controller", "q:5"]),
    (lambda: ko.simulate(CHARGE, formulation="wet"), "formulation", "wet", None),
    (lambda: ko.tune(CHARGE, "pidd"), "controller", "pidd",
     ["tune", "charge", "--controller", "pidd"]),
    (lambda: ko.tune(CHARGE, "p", method="bfgs"), "method", "bfgs",
     ["tune", "charge", "--controller", "p", "--method", "bfgs"]),
    (lambda: ko.tune(CHARGE, "p", bounds="kp=5:1"), "bounds", "kp=5:1",
     ["tune", "charge", "--controller", "p", "--bounds", "kp=5:1"]),
    (lambda: ko.tune(CHARGE, "p", metric="speed"), "metric", "speed",
     ["tune", "charge", "--controller", "p", "--metric", "speed"]),
    (lambda: ko.tune(CHARGE, "p", max_iterations=0), "max_iterations", "0",
     ["tune", "charge", "--controller", "p", "--max-iterations", "0"]),
    (lambda: ko.sweep(CHARGE, "pi", kp="1:2:0"), "kp", "1:2:0",
     ["sweep", "charge", "--controller", "pi", "--kp", "1:2:0"]),
    (lambda: ko.sweep(CHARGE, "p", kp="1:2:2", ki="1:2:2"), "ki", "",
     ["sweep", "charge", "--controller", "p", "--kp", "1:2:2", "--ki", "1:2:2"]),
    (lambda: ko.sweep(CHARGE, "p", kp=(1, 2)), "kp", "(1, 2)", None),
    (lambda: ko.sweep(CHARGE, "p", kp="1:10:10", shard="11/20"), "shard", "11/20",
     ["sweep", "charge", "--controller", "p", "--kp", "1:10:10", "--shard", "11/20"]),
    (lambda: ko.pareto(MTC, points=1), "points", "1",
     ["pareto", "min-time-charge", "--points", "1"]),
    (lambda: ko.closed_loop(MTC, "mpc", mpc_on_miss="never"), "mpc_on_miss", "never", None),
    (lambda: ko.Problem.builtin("nope"), "name", "nope", None),
    (lambda: ko.Problem.from_file("/nonexistent/x.json"), "path", "/nonexistent/x.json", None),
    (lambda: ko.Problem.from_dict({**MTC.to_dict(), "name": 5}), "name", "", None),
    (lambda: ko.Problem.from_dict({**MTC.to_dict(), "mesh": {"slip_intervals": float("nan")}}),
     "mesh.slip_intervals", "nan", None),
    (lambda: ko.Problem.from_dict({**MTC.to_dict(), "extra": object()}), "extra", "object", None),
    (lambda: CHARGE.with_set("params.mass_kg", float("inf")), "params.mass_kg", "inf", None),
]


@pytest.mark.parametrize("call,path,value,cli_args", CASES, ids=[c[1] + ":" + c[2] for c in CASES])
def test_bad_input_names_the_field(cli, tmp_path, call, path, value, cli_args):
    with pytest.raises(ko.KersInputError) as info:
        call()
    e = info.value
    assert isinstance(e, ValueError) and isinstance(e, ko.KersError) and e.exit_code == 2
    assert e.path == path, repr(e)
    assert (value in str(e.value)) if value else True, repr(e)
    assert e.allowed, repr(e)
    assert e.path in str(e) and e.allowed in str(e)
    if cli_args is not None:
        r = subprocess.run([str(cli), *cli_args, "--out", str(tmp_path / "o")],
                           capture_output=True, text=True)
        assert r.returncode == 2, r.stderr
        # The CLI names a keyword argument as its option (max_iterations: --max-iterations).
        option = "--" + path.replace("_", "-")
        assert option in r.stderr or path in r.stderr, (path, r.stderr)
        assert e.allowed in r.stderr, (e.allowed, r.stderr)


def test_malformed_json_is_a_parse_error(tmp_path):
    f = tmp_path / "bad.json"
    f.write_text('{"name": "x",\n  "scenario": }')
    with pytest.raises(ko.KersParseError) as info:
        ko.Problem.from_file(f)
    assert "line 2" in str(info.value) and info.value.exit_code == 2


def test_the_example_of_the_issue():
    """KersInputError(path="scenario.cft_index", value=9, allowed="0..7"), as the issue
    shows it (a value written as a number is a number)."""
    try:
        CHARGE.with_set("scenario.cft_index", 9)
    except ko.KersInputError as e:
        assert (e.path, e.value) == ("scenario.cft_index", 9)
        assert "0 to 7" in e.allowed
        assert repr(e).startswith("KersInputError(path='scenario.cft_index', value=9,")
    else:
        pytest.fail("no exception")


def test_a_problem_is_unchanged_by_a_refused_set():
    p = CHARGE.with_set("scenario.horizon_s", 3)
    with pytest.raises(ko.KersInputError):
        p.with_set("scenario.horizon_s", -1)
    assert p.overrides == ["scenario.horizon_s=3"]
    assert p.to_dict()["scenario"]["horizon_s"] == 3


def test_non_ascii_values_survive():
    """A name in any script round-trips; the results folder rule of the CLI does not
    apply (nothing is written)."""
    p = CHARGE.with_set("name", "ładowanie-充電-😀")
    assert p.name == "ładowanie-充電-😀"
    assert ko.simulate(p).problem == "ładowanie-充電-😀"


def test_wrong_problem_type_is_a_type_error():
    with pytest.raises(TypeError):
        ko.solve(42)  # type: ignore[arg-type]


def test_the_library_error_classes_are_distinct():
    """Numerical failures are KersNumericalError (not input errors): a step budget of 1."""
    p = CHARGE.with_set("integrator.max_steps", 1)
    with pytest.raises(ko.KersNumericalError) as info:
        ko.simulate(p)
    assert info.value.exit_code == 3


def test_a_value_that_contains_itself_is_refused_not_a_crash():
    """A list or dict that holds itself, or one nested absurdly deep, is bad input (it
    used to overflow the stack and kill the interpreter)."""
    loop = []
    loop.append(loop)
    deep = 0.0
    for _ in range(20000):
        deep = [deep]
    d = MTC.to_dict()
    d["params"]["self"] = d
    for call in (
        lambda: CHARGE.with_set("params.cft_ratios", loop),
        lambda: CHARGE.with_set("description", deep),
        lambda: ko.Problem.from_dict(d),
    ):
        with pytest.raises(ko.KersInputError) as info:
            call()
        assert "nested" in info.value.allowed, repr(info.value)


def test_numpy_booleans_are_booleans():
    np = pytest.importorskip("numpy")
    with pytest.raises(ko.KersInputError) as info:
        CHARGE.with_set("params.mass_kg", np.bool_(True))
    assert info.value.path == "params.mass_kg"


@pytest.mark.parametrize(
    "kwargs,path",
    [
        ({"kp": (1, 10, 2.7)}, "kp"),
        ({"kp": ("a", 10, 3)}, "kp"),
        ({"kp": (1, 10)}, "kp"),
        ({"kp": 5}, "kp"),
    ],
)
def test_sweep_ranges_are_checked(kwargs, path):
    with pytest.raises(ko.KersInputError) as info:
        ko.sweep("charge", "p", **kwargs)
    assert info.value.path == path, repr(info.value)


@pytest.mark.parametrize(
    "bounds,path",
    [({"kp": (1,)}, "bounds.kp"), ({"kp": None}, "bounds.kp"), ({"kp": ("x", 2)}, "bounds.kp"), (5, "bounds")],
)
def test_tune_bounds_are_checked(bounds, path):
    with pytest.raises(ko.KersInputError) as info:
        ko.tune("charge", "p", bounds=bounds)
    assert info.value.path == path, repr(info.value)


def test_the_constructor_points_to_the_factories():
    with pytest.raises(TypeError) as info:
        ko.Problem("min-time-charge")
    assert "Problem.builtin" in str(info.value)


@pytest.mark.parametrize(
    "call,path,value,cli_set",
    [
        (lambda: CHARGE.with_set("params.mass_kg", "770"), "params.mass_kg", '"770"',
         'params.mass_kg="770"'),
        (lambda: CHARGE.with_set("scenario.nonsense", 1), "scenario.nonsense", 1,
         "scenario.nonsense=1"),
        (lambda: CHARGE.with_set("params.clutch", 5), "params.clutch", 5, "params.clutch=5"),
        (lambda: CHARGE.with_set("params.cft_ratios", [0.1, "x"]), "params.cft_ratios[1]", '"x"',
         'params.cft_ratios=[0.1,"x"]'),
        (lambda: ko.Problem.from_dict({**CHARGE.to_dict(), "name": 5}), "name", 5, "name=5"),
    ],
)
def test_the_value_is_the_value_and_the_message_the_clis(cli, tmp_path, call, path, value, cli_set):
    """A field of the wrong type or an unknown field: `value` holds the value given (the
    library's message leaves it out), `str(e)` is the CLI's message."""
    with pytest.raises(ko.KersInputError) as info:
        call()
    e = info.value
    assert (e.path, e.value) == (path, value), repr(e)
    r = subprocess.run([str(cli), "simulate", "charge", "--set", cli_set, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and f"invalid input: {e}\n" in r.stderr, (str(e), r.stderr)


def test_an_unknown_problem_name_lists_the_builtins(cli, tmp_path):
    """A str that is neither a built-in nor a file is refused as the CLI refuses it, with
    the built-in names (not as a missing file alone)."""
    with pytest.raises(ko.KersInputError) as info:
        ko.solve("min-time-chrage")
    e = info.value
    assert (e.path, e.value) == ("problem", "min-time-chrage")
    assert all(n in e.allowed for n, _ in ko.builtins()), e.allowed
    r = subprocess.run([str(cli), "solve", "min-time-chrage", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and e.allowed in r.stderr, r.stderr
