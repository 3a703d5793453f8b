"""Params files and the parameter schema: one source of truth, bad values refused by name."""

from __future__ import annotations

import pytest

from piezo_openloop.params.files import ParamsError, dump_params, flatten, load_params, unflatten
from piezo_openloop.registry import validate


def test_flatten_roundtrip():
    tree = {"a": 1.0, "b": {"c": [1.0, 2.0], "d": {"e": "x"}}}
    assert flatten(tree) == {"a": 1.0, "b.c": [1.0, 2.0], "b.d.e": "x"}
    assert unflatten(flatten(tree)) == tree


def test_sections_merge_by_node_name(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n    x: {y: 1}\n"
        "/piezo/input_shaper:\n  ros__parameters:\n    enabled: false\n    x: {z: 2}\n"
        "/piezo/recorder:\n  ros__parameters:\n    storage: sqlite3\n"
    )
    shaper = load_params(f, "input_shaper")
    assert shaper == {"sample_rate_hz": 1000.0, "enabled": False, "x": {"y": 1, "z": 2}}
    assert "storage" not in shaper
    assert load_params(f, "recorder")["storage"] == "sqlite3"


def test_dump_then_load(tmp_path):
    f = tmp_path / "m.yaml"
    dump_params({"hysteresis": {"thresholds": [0.0, 1.0], "type": "pi"}}, f)
    assert load_params(f) == {"hysteresis": {"thresholds": [0.0, 1.0], "type": "pi"}}


@pytest.mark.parametrize(
    "text, message",
    [
        ("just text", "mapping of node names"),
        ("/**:\n  params: {}\n", "no 'ros__parameters'"),
        ("/**:\n  ros__parameters:\n    a:\n", "line 3: no value"),
        ("/**:\n  ros__parameters:\n    a: &x 1\n    b: *x\n", "aliases"),
        ("/**:\n  ros__parameters:\n    a: [{b: 1}]\n", "list of mappings"),
        ("/**:\n  ros__parameters:\n    a: [1, x]\n", "a list mixes int and str"),
        ("/**:\n  ros__parameters:\n    a: [1, 2.5]\n", "a list mixes float and int"),
        ("/**: [", "not valid YAML"),
    ],
)
def test_malformed_files_are_refused_naming_the_fault(tmp_path, text, message):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ParamsError, match=message) as err:
        load_params(f)
    assert str(f) in str(err.value)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParamsError, match="missing.yaml"):
        load_params(tmp_path / "missing.yaml")


def test_validate_fills_defaults_and_refuses_bad_values():
    out = validate("actuator_driver", {"limits": {"v_max": 150.0}})
    assert out["limits.v_max"] == 150.0 and out["limits.v_min"] == 0.0
    with pytest.raises(ParamsError, match="'limits.slew_rate_v_per_s'.*below"):
        validate("actuator_driver", {"limits": {"slew_rate_v_per_s": -1.0}})
    with pytest.raises(ParamsError, match="'limits.v_min': must be below"):
        validate("actuator_driver", {"limits": {"v_min": 10.0, "v_max": 5.0}})
    with pytest.raises(ParamsError, match="unknown parameter 'limit.v_max'"):
        validate("actuator_driver", {"limit": {"v_max": 5.0}})
    with pytest.raises(ParamsError, match="'pacing'"):
        validate("reference_generator", {"pacing": "fast"})
    with pytest.raises(ParamsError, match="'window': expected an integer"):
        validate("reference_generator", {"window": 2.5})


def test_model_subtrees_pass_through_to_the_model_classes():
    out = validate("hysteresis_inverse", {"hysteresis": {"type": "pi", "weights": [1.0]}})
    assert out["hysteresis.weights"] == [1.0]


def test_relative_model_file_is_relative_to_the_params_file(tmp_path):
    from piezo_openloop.graph.runconfig import resolve_run

    (tmp_path / "models").mkdir()
    cfg = tmp_path / "run.yaml"
    cfg.write_text(
        "/**:\n  ros__parameters:\n    sample_rate_hz: 1000.0\n"
        "/piezo/hysteresis_inverse:\n  ros__parameters:\n    model_file: models/m.yaml\n"
    )
    run = resolve_run(cfg, None, {"input_shaper": {"model_file": "x.yaml"}})
    assert run["hysteresis_inverse"]["model_file"] == str(tmp_path / "models" / "m.yaml")
    assert run["input_shaper"]["model_file"] == "x.yaml"


def test_a_params_text_parsed_twice_gives_independent_equal_documents():
    """parse_params parses each text once (params/files._yaml_document): what a caller
    changes in one result is not in the next; a bad text is refused every time."""
    from piezo_openloop.params.files import parse_params

    text = "/**/node:\n  ros__parameters:\n    a: [1.0, 2.0]\n    b: {c: 3}\n"
    first = parse_params(text, "node")
    first["a"].append(99.0)
    first["b"]["c"] = -1
    assert parse_params(text, "node") == {"a": [1.0, 2.0], "b": {"c": 3}}
    for _ in range(2):
        with pytest.raises(ParamsError, match="not valid YAML"):
            parse_params("node: [unclosed", "node")


# What rcl_yaml_param_parser's get_value (rcl/rcl_yaml_param_parser/src/parse.c, the
# Jazzy 9.2 sources) makes of each scalar, as rclpy reports it for a node given the file
# (test/ros/test_params_rcl.py compares a real node's parameters with this loader's).
RCL_SCALARS = {
    "30e-6": 30e-6,
    "1.0e7": 1.0e7,
    "1e3": 1000.0,
    ".5": 0.5,
    "-.5e-3": -0.5e-3,
    "+1.5": 1.5,
    "2.": 2.0,
    "08": 8.0,  # strtoll stops at '8' (octal), strtod reads it
    "12": 12,
    "+12": 12,
    "-0": 0,
    "0x10": 16,
    "010": 8,
    "9223372036854775808": 9.223372036854775808e18,  # int64 overflow: a double
    "true": True,
    "True": True,
    "TRUE": True,
    "yes": True,
    "on": True,
    "y": True,
    "Off": False,
    "n": False,
    "'7'": "7",
    '"1.5"': "1.5",
    "!!str 12": "12",
    "~": "~",
    "null": "null",
    "1_000": "1_000",
    "0o17": "0o17",
    "0b101": "0b101",
    "1e400": "1e400",  # strtod overflows (ERANGE): a string
    "1e-400": "1e-400",  # underflows (ERANGE): a string
    "12e": "12e",
    "1:30": "1:30",
    "0x1p3": 8.0,
}


@pytest.mark.parametrize("text, expected", list(RCL_SCALARS.items()))
def test_scalars_are_typed_as_rcl_types_them(text, expected):
    from piezo_openloop.params.files import parse_params

    got = parse_params(f"/**:\n  ros__parameters:\n    x: {text}\n")["x"]
    assert type(got) is type(expected) and got == expected


def test_yaml_infinities_and_nans_are_floats():
    import math

    from piezo_openloop.params.rcl_yaml import scalar_value

    assert scalar_value(".inf") == math.inf and scalar_value("-.Inf") == -math.inf
    assert math.isnan(scalar_value(".nan")) and math.isnan(scalar_value("nan"))
    assert scalar_value("infinity") == math.inf
    assert scalar_value("+.nan") == "+.nan"  # not in rcl's list, and not strtod's


def test_a_repeated_section_merges_into_the_first_as_in_rcl(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "/**/input_shaper:\n  ros__parameters:\n    a: 1\n    b: 2\n"
        "/**:\n  ros__parameters:\n    a: 3\n"
        "/**/input_shaper:\n  ros__parameters:\n    b: 4\n"
    )
    # rcl keeps one entry per node name, where the name first appears: /** (a: 3) is
    # applied after it, and b: 4 overwrites b: 2 inside it
    assert load_params(f, "input_shaper") == {"a": 3, "b": 4}


def test_sections_apply_as_rclpy_applies_them(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(
        "input_shaper:\n  ros__parameters:\n    root_only: 1\n"
        "/*/input_shaper:\n  ros__parameters:\n    one_level: 2\n"
        "/lab/input_shaper:\n  ros__parameters:\n    lab: 3\n"
        "piezo:\n  input_shaper:\n    ros__parameters:\n      nested: 4\n"
    )
    assert load_params(f, "input_shaper") == {"one_level": 2, "nested": 4}
    assert load_params(f, "/lab/input_shaper") == {"one_level": 2, "lab": 3}
    assert load_params(f, "/input_shaper") == {"root_only": 1}


@pytest.mark.parametrize("command", ["run", "simulate"])
@pytest.mark.parametrize(
    "where, text, fragments",
    [
        (
            "--config",
            "/**/actuator_driver:\n  ros__parameters:\n    limits: {v_max: 150.0}\n"
            "/**/actuator_drivr:\n  ros__parameters:\n    limits: {v_max: 10.0}\n",
            [
                "section '/**/actuator_drivr' applies to no node of the open_loop graph",
                "did you mean '/**/actuator_driver'?",
            ],
        ),
        (
            "--scenario",
            "/**/reference_generatr:\n  ros__parameters:\n    scenario: {type: step}\n",
            ["section '/**/reference_generatr'", "did you mean '/**/reference_generator'?"],
        ),
        (
            "--config",
            "/lab/actuator_driver:\n  ros__parameters:\n    limits: {v_max: 10.0}\n",
            ["section '/lab/actuator_driver' applies to no node", "run as /piezo/<node>"],
        ),
        (
            "--set",
            "actuator_drivr:limits.v_max=10.0",
            ["node 'actuator_drivr' (--set)", "did you mean 'actuator_driver'?"],
        ),
    ],
)
def test_a_typo_in_a_section_or_a_set_node_is_one_line_exit_2(
    tmp_path, capsys, command, where, text, fragments
):
    """Issue 25: a section that applies to no node of the graph, or a --set for a node the
    graph has not, stops run and simulate before anything starts: one line naming the
    close match, exit status 2."""
    from piezo_openloop.cli.main import main

    if where == "--set":
        arg = text
    else:
        arg = str(tmp_path / "typo.yaml")
        (tmp_path / "typo.yaml").write_text(text)
    out = ["--out", str(tmp_path / "out.csv")] if command == "simulate" else []
    out = out or ["--bag", str(tmp_path / "bag")]
    status = main([command, where, arg, *out])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    for fragment in fragments:
        assert fragment in err
    assert not (tmp_path / "bag").exists() and not (tmp_path / "out.csv").exists()


def test_sections_of_the_graph_and_set_values_as_rcl_reads_them_pass():
    import argparse

    from piezo_openloop.cli.commands import _overrides
    from piezo_openloop.graph.runconfig import resolve_run

    sets = ["actuator_driver:limits.v_max=1.2e2", "*:samples_per_message=1"]
    overrides = _overrides(argparse.Namespace(set=sets))
    assert overrides["actuator_driver"]["limits"]["v_max"] == 120.0  # YAML 1.1: a string
    run = resolve_run("default", "staircase", overrides)
    assert run["actuator_driver"]["limits.v_max"] == 120.0
    assert run["actuator_driver"]["limits.v_min"] == -30.0  # default.yaml's section


def test_near_misses_are_typos_of_the_node_name_only():
    from piezo_openloop.params.files import near_misses, params_file_args

    keys = ["/**", "/**/actuator_drivr", "/lab/actuator_driver", "/**/camera_driver", "/*/x"]
    assert near_misses(keys, "actuator_driver") == ["/**/actuator_drivr"]
    argv = ["exe", "--params-file", "no", "--ros-args", "--params-file", "a.yaml", "-p", "x:=1"]
    argv += ["--", "--params-file", "no", "--ros-args", "--params-file", "b.yaml"]
    assert params_file_args(argv) == ["a.yaml", "b.yaml"]


def test_written_params_read_back_as_written_where_yaml_1_1_and_rcl_differ(tmp_path):
    """dump_params and the run's params file quote the strings rcl would read as another
    type (a channel 'y' is a bool to rcl, '08' a float), which PyYAML leaves plain."""
    from piezo_openloop.graph.runconfig import resolve_run, run_params_yaml
    from piezo_openloop.params.files import parse_params

    tree = {"channels": ["x", "y"], "a": "08", "b": "1e3", "c": "on", "d": 1.5e-6, "e": 3}
    dump_params(tree, tmp_path / "p.yaml")
    assert load_params(tmp_path / "p.yaml") == tree
    run = resolve_run("default", "staircase", {"*": {"channels": ["x", "y"]}})
    assert parse_params(run_params_yaml(run), "input_shaper")["channels"] == ["x", "y"]


def test_a_config_reused_for_the_other_graph_may_name_any_node_of_the_package(tmp_path):
    """resolve_run(graph=...) (the thesis-pi study runs closed_loop_pi.yaml open-loop):
    sections for the other graph's nodes are legal; a typo still is not."""
    from piezo_openloop.graph.runconfig import resolve_run

    assert "pi_controller" in resolve_run("default", "staircase", graph="closed_loop")
    assert "input_shaper" in resolve_run("closed_loop_pi", None, graph="open_loop")
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**/pi_controllr:\n  ros__parameters:\n    kp: 1.0\n")
    with pytest.raises(ParamsError, match="no node of this package; did you mean '/\\*\\*/pi_"):
        resolve_run(typo, None, graph="open_loop")
