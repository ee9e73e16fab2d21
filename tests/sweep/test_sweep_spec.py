"""Sweep specs: the shipped ones parse and expand to the points they promise; spec arguments
become the run arguments `run` takes; bad specs are rejected before anything runs, naming the
file and the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from helpers.procs import ROOT
from quickster_hil.sweep import run_args
from quickster_hil.sweep.backends import runtime_env
from quickster_hil.sweep.points import expand, grid_values, make_point
from quickster_hil.sweep.spec import SHIPPED, SpecError, load_spec

SHIPPED_GROUPS = {"push_map": 32, "push_phases": 24, "terrain_drops": 4, "top_speed": 5, "energy": 12}


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_every_shipped_spec_parses_and_expands():
    assert sorted(p.stem for p in SHIPPED.glob("*.toml")) == sorted(SHIPPED_GROUPS)
    for name, groups in SHIPPED_GROUPS.items():
        spec = load_spec(name)
        assert len(expand(spec)) == groups, name
        assert spec.description


def test_push_map_points_push_from_every_direction_at_every_phase():
    spec = load_spec("push_map")
    assert spec.bisect.name == "push_impulse_ns" and (spec.bisect.low, spec.bisect.high) == (10, 120)
    points = [make_point(spec, {**v, "push_impulse_ns": 40.0}) for v in grid_values(spec)]
    pushes = {run_args.parse_run_argv(list(p.argv)).push[0] for p in points}
    assert len(pushes) == 32
    assert {(p.direction_deg, p.t_s) for p in pushes} == {(d, t) for d in (0, 45, 90, 135, 180, 225, 270, 315)
                                                          for t in (8.0, 8.15, 8.3, 8.45)}
    assert all(p.force_n * p.duration_s == pytest.approx(40.0) and p.duration_s == 0.1 for p in pushes)
    parsed = run_args.parse_run_argv(list(points[0].argv))
    assert (parsed.vx, parsed.duration, parsed.state_source) == (0.5, 11.6, "estimate")
    assert points[0].event_s == 8.0 and points[0].duration_s == 11.6


def test_terrain_drop_energy_and_config_keys_become_run_arguments():
    argv = run_args.run_argv("walk", {"terrain_time_s": 9.0, "terrain_drop_m": 0.1, "realtime": False,
                                      "controller.walking.alip.lam": 0.2,
                                      "controller.walking.height_control": "pelvis_height",
                                      "controller.walking.rolling_contact.enabled": False, "seed": 3})
    args = run_args.parse_run_argv(argv)
    assert args.terrain[0].t_s == 9.0 and args.terrain[0].height_m == -0.1
    assert not args.realtime and args.seed == 3
    assert sorted(args.controller_set) == ['walking.alip.lam=0.2', 'walking.height_control="pelvis_height"',
                                           "walking.rolling_contact.enabled=false"]


def test_point_keys_follow_the_run_arguments_only():
    spec = load_spec("top_speed")
    a, b = (make_point(spec, v) for v in grid_values(spec)[:2])
    assert a.key != b.key and a.key == make_point(spec, grid_values(spec)[0]).key
    assert a.folder.startswith("vx=1-") and a.folder.endswith(a.key)


@pytest.mark.parametrize("text, key", [
    ('scenario = "walk"\ngrd = 1\n', "'grd'"),
    ('scenario = "walk"\n[args]\nvxx = 0.5\n', "'vxx'"),
    ('scenario = "walk"\n[args]\nlcm_url = "udpm://239.255.76.67:7667?ttl=0"\n', "'lcm_url'"),
    ('scenario = "walk"\n[grid]\nvx = []\n', "'vx' has no values"),
    ('scenario = "walk"\n[grid]\nvx = 0.5\n', "'vx' must be an array"),
    ('scenario = "walk"\n[bisect]\npush_impulse_ns = { low = 120, high = 10, resolution = 5 }\n',
     "low (120) must be < high (10)"),
    ('scenario = "walk"\n[bisect]\npush_impulse_ns = { low = 10, high = 10, resolution = 5 }\n',
     "low (10) must be < high (10)"),
    ('scenario = "walk"\n[bisect]\npush_impulse_ns = { low = 1, high = 10 }\n', "missing 'resolution'"),
    ('scenario = "walk"\n[grid]\n"controller.walking.alip.lamb" = [0.1]\n', "'walking.alip.lamb'"),
    ('scenario = "walk"\n[args]\n"sim.nosie.enabled" = false\n', "'nosie.enabled'"),
    ('scenario = "walk"\n[args]\n"ctrl.walking.alip.lam" = 0.1\n', "'ctrl.walking.alip.lam'"),
    ('scenario = "walk"\n[grid]\nvx = [0.1]\n[bisect]\nvx = { low = 0, high = 1, resolution = 0.1 }\n',
     "'vx' is both"),
    ('scenario = "walk"\n[args]\nduration = 5\npush_time_s = 6.0\npush_impulse_ns = 10\n', "push_time_s"),
    ('scenario = "walk"\n[grid]\nstate_source = ["estimate", "guess"]\n', "state_source = 'guess'"),
    ('scenario = "walk"\n[args]\npush_time_s = 3.0\n', "push_force_n"),
    ('scenario = "walk"\nrecord = "video"\n', "'record'"),
])
def test_a_bad_spec_is_rejected_naming_its_file_and_key(tmp_path, text, key):
    path = write(tmp_path, text, "bad_spec.toml")
    with pytest.raises(SpecError) as error:
        expand(load_spec(path))
    assert str(path) in str(error.value) and key in str(error.value)


def test_the_cli_rejects_a_bad_spec_before_anything_runs(tmp_path):
    path = write(tmp_path, 'scenario = "walk"\n[grid]\n"controller.walking.alip.lamb" = [0.0, 0.2]\n')
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "quickster_hil", "sweep", str(path), "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert str(path) in done.stderr and "walking.alip.lamb" in done.stderr
    assert not out.exists()


def test_shipping_sends_this_tree_and_its_pinned_dependencies():
    import tomllib

    env = runtime_env(ship=True, ship_pip=True)
    assert Path(env["working_dir"]) == ROOT and ".venv" in env["excludes"] and ".git" in env["excludes"]
    pins = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert env["pip"] == pins and any(p.startswith("ray==") for p in pins)
    assert runtime_env(ship=False, ship_pip=False) is None
