"""Fuzzing configuration files: loading succeeds with a valid Config or raises ConfigError, nothing else.

Random and malformed files (random text, binary junk, valid YAML of the wrong shape, the
default configuration with one field replaced by a bad value, unknown keys, missing
sections, unreadable paths) go through :func:`load_config` and the command line. A
:class:`ConfigError` must be one line naming the offending field by its dotted path and
showing the offending value; an accepted configuration must build every simulation object
and survive a YAML round trip.
"""

from __future__ import annotations

import copy
import inspect
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safestop import cli
from safestop.config import (
    MAX_FILE_BYTES,
    PLANT_SUBSTEPS,
    Config,
    ConfigError,
    config_to_yaml,
    default_config,
    load_config,
    parse_config,
)

BASE = yaml.safe_load(config_to_yaml(default_config()))
SECTIONS = list(BASE)
FIELDS = [(s, k) for s in SECTIONS for k in BASE[s]]
FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

# --- strategies -------------------------------------------------------------------------
printable = st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=20)
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True), printable,
)
specials = st.sampled_from([
    math.nan, math.inf, -math.inf, -1, -1.0, 0, 0.0, -0.0, 1e-320, 1e300, -1e300, 10**20, True, False, None,
    "", "abc", "nan", "inf", "-1", "1e-3", [], {}, [1, 2], {"a": 1}, [None], [[]], "yes", "off",
])
yaml_values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(printable, inner, max_size=4)), max_leaves=12)


def _near(default):
    """Values around a valid default: scaled, negated, zero, huge, and element-wise for lists."""
    if isinstance(default, bool) or not isinstance(default, (int, float, list)):
        return st.nothing()
    if isinstance(default, list):
        return st.one_of(
            st.lists(st.floats(-10, 10), min_size=0, max_size=len(default) + 2),
            st.tuples(st.integers(0, len(default) - 1), st.one_of(specials, scalars)).map(
                lambda iv: [iv[1] if j == iv[0] else x for j, x in enumerate(default)]),
        )
    factors = st.sampled_from([-1.0, 0.0, 1e-9, 0.5, 1.5, 3.0, 1e6, 1e300])
    return factors.map(lambda f: type(default)(default * f) if isinstance(default, float) else int(default * f))


def bad_value(default):
    return st.one_of(specials, scalars, yaml_values, _near(default))


# --- checks -----------------------------------------------------------------------------
def _shown(value) -> list[str]:
    """How a scalar value may appear in the message, as given or as converted (empty: no check)."""
    if value is None or isinstance(value, (bool, float)):
        return [repr(value)]
    if isinstance(value, int):
        return [repr(value), repr(float(value))] if len(repr(value)) <= 40 else []
    if isinstance(value, str) and len(value) <= 20 and value.isprintable():
        forms = [repr(value)]
        try:
            forms.append(repr(float(value)))
            forms.append(repr(int(value)))
        except ValueError:
            pass
        return forms
    return []


def _check_error(exc: ConfigError, path: str | None, value=None, check_value: bool = False) -> None:
    msg = str(exc)
    assert "\n" not in msg, msg
    assert msg.isprintable(), msg
    assert len(msg) < 2000, msg
    if path is not None:
        assert path in msg, f"{path!r} not named in: {msg}"
    if check_value:
        shown = _shown(value)
        if shown:
            assert any(f in msg for f in shown), f"value {value!r} not shown in: {msg}"


def _walk_floats(x):
    if isinstance(x, float):
        yield x
    elif isinstance(x, dict):
        for v in x.values():
            yield from _walk_floats(v)
    elif isinstance(x, (list, tuple)):
        for v in x:
            yield from _walk_floats(v)


def _check_usable(cfg: Config) -> None:
    """An accepted configuration builds every simulation object and round-trips through YAML."""
    from safestop.factory import (
        make_constraints,
        make_generator,
        make_human,
        make_options,
        make_robot,
        make_solver_from,
        make_supervisor_settings,
    )

    assert isinstance(cfg, Config)
    assert all(math.isfinite(x) for x in _walk_floats(cfg.model_dump()))
    robot = make_robot(cfg)
    make_generator(cfg, robot)
    make_human(cfg)
    make_supervisor_settings(cfg)
    for cs in cfg.study.constraint_sets:
        make_constraints(cfg, robot, cs)
    make_solver_from(cfg)
    make_options(cfg)
    assert parse_config(yaml.safe_load(config_to_yaml(cfg))) == cfg


def _load_text(tmp: Path, data: bytes | str):
    p = tmp / "fuzz.yaml"
    p.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass"))
    try:
        return load_config(p)
    except ConfigError as exc:
        _check_error(exc, None)
        return exc


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


# --- random files -----------------------------------------------------------------------
yaml_tokens = st.sampled_from([
    ":", ": ", "- ", "-", "[", "]", "{", "}", ",", "&a ", "*a", "&b ", "*b", "!!", "!!str ", "!!float ", "!!int ",
    "!!binary ", "!!python/object:os.system ", "!!set ", "!!timestamp ", "<<: ", "? ", "|", ">", "\n", "\n  ",
    "\t", "  ", "'", '"', "#", "---\n", "...\n", "%YAML 1.1\n", "%TAG ! x\n", "\\", "\x00", "\ufeff", "é",
    "robot", "supervisor", "period", "study", "approaches", "start", "0.001", "1e-3", ".nan", ".inf", "-.inf",
    "2001-13-45", "0x1F", "0o17", "1_000", "1:20", "~", "null", "yes", "no", "on", "true", "[1, 2]", "{a: 1}",
])


@FUZZ
@given(st.one_of(st.lists(yaml_tokens, max_size=30).map("".join), st.text(max_size=200)))
def test_random_text_loads_or_fails_cleanly(tmp, text):
    out = _load_text(tmp, text)
    if isinstance(out, Config):
        _check_usable(out)


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=300))
def test_binary_junk_loads_or_fails_cleanly(tmp, data):
    out = _load_text(tmp, data)
    if isinstance(out, Config):
        _check_usable(out)


@FUZZ
@given(yaml_values)
def test_valid_yaml_of_any_shape_loads_or_fails_cleanly(tmp, data):
    out = _load_text(tmp, yaml.safe_dump(data))
    if isinstance(out, Config):
        _check_usable(out)
    elif not (data is None or isinstance(data, dict)):
        assert "top level must be a mapping" in str(out)


@FUZZ
@given(st.dictionaries(st.sampled_from(SECTIONS), yaml_values, max_size=4))
def test_sections_of_any_shape_load_or_fail_cleanly(tmp, data):
    out = _load_text(tmp, yaml.safe_dump(data))
    if isinstance(out, Config):
        _check_usable(out)
    else:
        bad = [s for s, v in data.items() if not isinstance(v, dict) and v is not None]
        if bad:
            assert any(s in str(out) for s in bad)


# --- the default configuration with one field replaced ----------------------------------
@settings(max_examples=200, deadline=None)
@given(st.data())
def test_one_bad_field_is_named_with_its_value(tmp, data):
    section, key = data.draw(st.sampled_from(FIELDS), label="field")
    value = data.draw(bad_value(BASE[section][key]), label="value")
    d = copy.deepcopy(BASE)
    d[section][key] = value
    out = _load_text(tmp, yaml.safe_dump(d))
    if isinstance(out, Config):
        _check_usable(out)
    else:
        _check_error(out, f"{section}.{key}", value, check_value=True)


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_unknown_keys_are_named(tmp, data):
    where = data.draw(st.sampled_from([None, *SECTIONS]), label="section")
    key = data.draw(st.one_of(printable.filter(lambda k: k.strip() != "" and k not in BASE.get(where, BASE)),
                              st.integers(-5, 5)), label="key")
    d = copy.deepcopy(BASE)
    (d if where is None else d[where])[key] = data.draw(scalars, label="value")
    out = _load_text(tmp, yaml.safe_dump(d))
    assert isinstance(out, ConfigError)
    # The key as YAML reads it back (a key like "1" or "null" may come back as another type).
    back = yaml.safe_load(yaml.safe_dump(d))
    back_key = next(iter(set(back if where is None else back[where]) - set(BASE if where is None else BASE[where])))
    assert ("unknown key" if isinstance(back_key, str) else "Keys should be strings") in str(out)
    assert (str(back_key) if where is None else f"{where}.{back_key}") in str(out)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_missing_sections_and_keys_take_the_defaults(tmp, data):
    d = copy.deepcopy(BASE)
    for s in data.draw(st.lists(st.sampled_from(SECTIONS), unique=True), label="drop sections"):
        del d[s]
    for s, k in data.draw(st.lists(st.sampled_from(FIELDS), unique=True, max_size=8), label="drop keys"):
        d.get(s, {}).pop(k, None)
    assert _load_text(tmp, yaml.safe_dump(d)) == default_config()


# --- specific holes the fuzzing found ----------------------------------------------------
@pytest.mark.parametrize(("text", "words"), [
    ("supervisor: {reaction_time: .inf}", "supervisor.reaction_time"),   # was OverflowError
    ("supervisor: {period: .nan}", "supervisor.period"),
    ("robot: {base_position: [.nan, 0, 0.8]}", "robot.base_position[0]"),  # NaN was accepted
    ("human: {x_path: .inf}", "human.x_path"),
    ("stop: {t_max: .inf}", "stop.t_max"),
    ("study: {approaches: [[1]]}", "study.approaches[0]"),               # was TypeError
    ("study: {approaches: [true]}", "study.approaches[0]"),              # was path_consistent
    ("study: {approaches: [1, path_consistent]}", "study.approaches[1]"),
    ("trajectory: {n_points: on}", "trajectory.n_points"),               # was 1
    ("supervisor: {period: yes}", "supervisor.period"),                  # was 1.0 s
    ("trajectory: {start: !!set {0.1, 0.2}}", "trajectory.start"),       # was reordered
    ("trajectory: {start: [0, 0]}", "trajectory.start"),                 # crashed the generator
    ("trajectory: {start: [0, -0.785, 0, 0.5, 0, 1.571, 0.785]}", "trajectory.start[3]"),
    ("human: {v_peak: 1.5}", "human.v_peak"),                            # crashed WalkingMotion
    ("human: {y_end: -1.0}", "human.y_end"),
    ("stop: {n_instants: 1000000000}", "stop.n_instants"),              # MemoryError
    ("supervisor: {period: 1.0e-9, reaction_time: 0.0}", "supervisor.period"),
    ("simulation: {kd: 4000}", "simulation.kd"),                        # unstable tracking
    ("trajectory: {duration: 1.0e-5}", "trajectory.duration"),
    ("supervisor:\n  period: 0.002\n  period: 0.001\n", "twice"),        # last one silently won
    ("a: &a [1, 2]\nb: *a\nc: &c [*c]\n", "unknown key"),
    ("2001-13-45", "not valid YAML"),                                    # was ValueError
    ("a: !!timestamp 99999-01-01", "not valid YAML"),                    # was AttributeError
    ("!!float abc", "not valid YAML"),
    ("[" * 5000, "nested too deeply"),                                   # was RecursionError
    (b"\xff\xfe\x00junk", "not UTF-8"),                                  # was UnicodeDecodeError
    ("", None),
    ("# only a comment\n", None),
    ("robot:\nhuman:\n", None),
])
def test_known_bad_files(tmp, text, words):
    out = _load_text(tmp, text)
    if words is None:
        assert out == default_config()
    else:
        assert isinstance(out, ConfigError), out
        assert words in str(out)


def test_numeric_strings_from_yaml_1_1_still_load(tmp):
    # PyYAML reads 1e-3 (no dot) as a string; it must keep meaning 0.001.
    cfg = _load_text(tmp, "supervisor: {period: 1e-3, reaction_time: 5e-3}\nstop: {t_max: '2'}\n")
    assert cfg.supervisor.period == 0.001 and cfg.supervisor.reaction_time == 0.005 and cfg.stop.t_max == 2.0


def test_alias_bomb_is_refused_quickly(tmp):
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, 9)]
    lines.append("trajectory: {start: *l8}")
    t0 = time.perf_counter()
    out = _load_text(tmp, "\n".join(lines))
    assert isinstance(out, ConfigError) and time.perf_counter() - t0 < 5.0


def test_plant_substeps_match_the_plant():
    from safestop.simulation.plant import Plant

    assert inspect.signature(Plant).parameters["substeps"].default == PLANT_SUBSTEPS


# --- paths ------------------------------------------------------------------------------
def _paths(tmp: Path) -> list:
    big = tmp / "big.yaml"
    with big.open("wb") as f:
        f.truncate(MAX_FILE_BYTES + 10)
    paths = [tmp / "missing.yaml", tmp / "no" / "such" / "dir.yaml", tmp, "", "a\x00b.yaml",
             "x" * 5000, big, str(tmp / "line\nbreak.yaml")]
    if os.path.exists("/dev/zero"):
        paths.append("/dev/zero")
    if os.geteuid() != 0:
        locked = tmp / "locked.yaml"
        if not locked.exists():
            locked.write_text("robot: {}\n")
            locked.chmod(0)
        paths.append(locked)
    return paths


def test_unreadable_and_missing_paths(tmp):
    for p in [*_paths(tmp), None, 3.5]:
        with pytest.raises(ConfigError) as info:
            load_config(p)
        _check_error(info.value, None)


# --- the command line -------------------------------------------------------------------
def _run_cli(argv, capsys):
    with mock.patch.object(cli, "_study", return_value=0) as study:
        rc = cli.main(argv)
    err = capsys.readouterr().err
    return rc, err, study.called


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_command_line_refuses_bad_files_in_one_line(tmp, capsys, data):
    section, key = data.draw(st.sampled_from(FIELDS), label="field")
    value = data.draw(bad_value(BASE[section][key]), label="value")
    d = copy.deepcopy(BASE)
    d[section][key] = value
    p = tmp / "cli.yaml"
    p.write_text(yaml.safe_dump(d))
    try:
        load_config(p)
        valid = True
    except ConfigError:
        valid = False
    rc, err, ran = _run_cli(["study", str(p), "--out", str(tmp / "out")], capsys)
    if valid:
        assert rc == 0 and ran
    else:
        assert rc == 2 and not ran
        assert err.startswith("safestop: ") and err.count("\n") == 1 and "Traceback" not in err
        assert f"{section}.{key}" in err


def test_command_line_refuses_bad_paths_in_one_line(tmp, capsys):
    for p in _paths(tmp):
        rc, err, ran = _run_cli(["study", str(p)], capsys)
        assert rc == 2 and not ran, err
        assert err.startswith("safestop: ") and err.count("\n") == 1 and "Traceback" not in err


def test_command_line_in_a_subprocess_prints_one_line_and_no_traceback(tmp):
    bad = tmp / "bad.yaml"
    bad.write_text("supervisor:\n  period: -1\n")
    junk = tmp / "junk.yaml"
    junk.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    for argv, words in [
        (["study", str(bad)], "supervisor.period"),
        (["run", "--config", str(bad)], "supervisor.period"),
        (["study", str(junk)], "not UTF-8"),
        (["study", str(tmp / "nope.yaml")], "No such file"),
    ]:
        proc = subprocess.run([sys.executable, "-m", "safestop.cli", *argv], capture_output=True, text=True,
                              env=env, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert words in proc.stderr
        if words == "supervisor.period":
            assert "(got -1)" in proc.stderr
        assert proc.stdout == ""
