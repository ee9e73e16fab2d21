"""The default process plan, the --process-cmd developer override, resolved process configs."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import pytest

from quickster_hil.config import ConfigError
from quickster_hil.process_plan import (LOGGER_NICE, LOGGER_RR_PRIORITY, REALTIME_NICE, RunOptions, expand,
                                        full_plan, parse_process_cmd, process_specs, write_process_configs)

URL = "udpm://239.255.76.67:7701?ttl=0"
MODEL = "/models/robot.xml"


def plan(tmp_path, **kw):
    options = RunOptions(lcm_url=URL, model=MODEL, **kw)
    specs = process_specs(options, tmp_path)
    return {s.name: s for s in full_plan(options, tmp_path, specs, [tmp_path / "a.toml", tmp_path / "b.toml"])}


def test_default_plan_starts_the_real_processes_in_order(tmp_path):
    p = plan(tmp_path)
    assert list(p) == ["logger", "recorder", "estimator", "sim", "controller"]
    stage = {name: s.stage for name, s in p.items()}
    assert stage["logger"] < stage["recorder"] == stage["estimator"] < stage["sim"] == stage["controller"]
    stop = {name: s.stop_order for name, s in p.items()}
    assert stop["controller"] < stop["sim"] == stop["estimator"] < stop["recorder"] < stop["logger"]
    for name in ("sim", "estimator", "controller", "recorder"):
        assert p[name].argv[:4] == (sys.executable, "-m", "quickster_hil", name)
        assert p[name].argv[p[name].argv.index("--lcm-url") + 1] == URL
        assert p[name].ready == "heartbeat"
    assert Path(p["logger"].argv[0]).name == "lcm-logger"
    assert p["logger"].argv[-1] == str(tmp_path / "log.lcm")
    assert f"--lcm-url={URL}&recv_buf_size=4194304" in p["logger"].argv
    assert p["logger"].ready == "lcm_socket"


def test_recorder_gets_the_rrd_path_and_each_config_file(tmp_path):
    argv = plan(tmp_path)["recorder"].argv
    assert argv[argv.index("--out") + 1] == str(tmp_path / "recording.rrd")
    assert [argv[i + 1] for i, a in enumerate(argv) if a == "--config-file"] == \
        [str(tmp_path / "a.toml"), str(tmp_path / "b.toml")]


def test_options_reach_the_right_process(tmp_path):
    p = plan(tmp_path, state_source="truth", realtime=True, seed=7, sim_set=("noise.enabled=false",),
             controller_set=("gait.T=0.6",), recorder=False)
    assert "recorder" not in p
    assert "estimator" in p  # always, so its error can be measured with --state-source truth
    assert p["controller"].argv[-4:] == ("--state-source", "truth", "--set", "gait.T=0.6")
    assert p["sim"].argv[-5:] == ("--realtime", "--seed", "7", "--set", "noise.enabled=false")
    assert "--set" not in p["estimator"].argv


def test_process_cmd_replaces_one_child_with_placeholders_filled(tmp_path):
    cmd = parse_process_cmd(["controller={python} tests/helpers/pd_responder.py --lcm-url {lcm_url} --name 'my ctl'"])
    p = plan(tmp_path, process_cmd=cmd)
    assert p["controller"].argv == (sys.executable, "tests/helpers/pd_responder.py", "--lcm-url", URL,
                                    "--name", "my ctl")
    assert p["sim"].argv[3] == "sim"  # the others are untouched


@pytest.mark.parametrize("items, message", [
    (["controller"], "NAME=COMMAND"),
    (["controller="], "NAME=COMMAND"),
])
def test_process_cmd_syntax_errors(items, message):
    with pytest.raises(ConfigError, match=message):
        parse_process_cmd(items)


def test_unknown_process_and_placeholder_are_named():
    with pytest.raises(ConfigError, match="unknown process 'planner'"):
        RunOptions(lcm_url=URL, model=MODEL, process_cmd={"planner": "x"})
    with pytest.raises(ConfigError, match=r"unknown placeholder \{port\}"):
        expand("x --port {port}", {"lcm_url": URL})


def test_bad_overrides_and_state_source_are_config_errors():
    with pytest.raises(ConfigError, match="--sim-set"):
        RunOptions(lcm_url=URL, model=MODEL, sim_set=("noise.enabled",))
    with pytest.raises(ConfigError, match="state_source"):
        RunOptions(lcm_url=URL, model=MODEL, state_source="guess")


FAKE_CLI = '''
from dataclasses import dataclass
from quickster_hil.cli_common import add_common, parse_overrides

@dataclass(frozen=True)
class FakeConfig:
    gain: float = 1.0
    seed: int = 0

def add_arguments(parser):
    add_common(parser)
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--realtime", action="store_true")

def resolve_config(args):
    overrides = parse_overrides(args.set)
    return FakeConfig(gain=overrides.get("gain", 1.0), seed=args.seed or 0)
'''


def test_resolved_config_is_written_from_the_process_cli_hook(tmp_path, monkeypatch):
    (tmp_path / "fake_sim_cli.py").write_text(textwrap.dedent(FAKE_CLI))
    monkeypatch.syspath_prepend(str(tmp_path))
    options = RunOptions(lcm_url=URL, model=MODEL, seed=5, sim_set=("gain=2.5",))
    specs = process_specs(options, tmp_path)
    written = write_process_configs(specs, tmp_path, {"sim": "fake_sim_cli", "estimator": "no_such_module_xyz"})
    assert written == [tmp_path / "sim.toml"]
    assert (tmp_path / "sim.toml").read_text() == "gain = 2.5\nseed = 5\n"
    overridden = process_specs(RunOptions(lcm_url=URL, model=MODEL, process_cmd={"sim": "{python} x.py"}), tmp_path)
    assert write_process_configs(overridden, tmp_path, {"sim": "fake_sim_cli"}) == []


def test_a_real_time_run_raises_the_robot_side_and_the_logger(tmp_path):
    p = plan(tmp_path, realtime=True)
    assert {name: s.nice for name, s in p.items()} == {"logger": LOGGER_NICE, "recorder": None, "sim": REALTIME_NICE,
                                                       "estimator": REALTIME_NICE, "controller": REALTIME_NICE}
    assert REALTIME_NICE < LOGGER_NICE < 0  # the robot side first, and the logger before the rest
    assert {name: s.rr_priority for name, s in p.items() if s.rr_priority is not None} == {"logger": LOGGER_RR_PRIORITY}


def test_a_lockstep_run_raises_only_the_logger(tmp_path):
    p = plan(tmp_path)
    assert {name: s.nice for name, s in p.items() if s.nice is not None} == {"logger": LOGGER_NICE}
    assert {name: s.rr_priority for name, s in p.items() if s.rr_priority is not None} == {"logger": LOGGER_RR_PRIORITY}
