"""``+setup=turtlebot3``: every arena experiment composes for the robot, from the arena file."""

from __future__ import annotations

import pytest
import yaml

from oslkit.app import compose
from oslkit.errors import ConfigError

ARENA_EXPERIMENTS = ["arena_moth", "arena_3shot", "arena_adaptive_hint", "arena_adaptive_nohint",
                     "arena_hint_only", "arena_knn", "arena_dqn"]


@pytest.mark.parametrize("experiment", ARENA_EXPERIMENTS)
def test_every_arena_experiment_composes_for_the_robot(experiment, cache_dir):
    cfg = compose([f"+experiment={experiment}", "+setup=turtlebot3", f"cache_dir={cache_dir}"])
    assert cfg.experiment == experiment
    assert (cfg.platform.name, cfg.platform.version) == ("ros", 1)
    assert cfg.actuator.name == "turtlebot3" and cfg.plume_source.name == "none"
    assert {cfg.sensors.chemical.name, cfg.sensors.anemometer.name} == {"mq3_ros",
                                                                         "windsonic_ros"}
    # the arena file's room, starts and geofence (hardware/arena.yaml)
    assert (cfg.world.name, cfg.world.x_max, cfg.world.y_min) == ("map", 820.0, -165.0)
    assert cfg.episode.start.positions[1] == [540.0, 90.0]
    assert cfg.episode.geofence_margin_m == 0.25 and cfg.episode.batch_size == 1
    assert cfg.actuator.starts[0]["name"] == "S1" and cfg.actuator.prompt is True
    # the arena's speeds and limits (+setup=arena) stay
    assert (cfg.motion.speed_mps, cfg.episode.time_limit_s) == (0.1, 120.0)


def test_hardware_settings_reach_the_components(cache_dir):
    cfg = compose(["+experiment=arena_moth", "+setup=turtlebot3", "hardware.ros=2",
                   "hardware.return_to_start=true", "hardware.prompt=false",
                   f"cache_dir={cache_dir}"])
    assert cfg.platform.version == 2
    assert cfg.actuator.return_to_start is True and cfg.actuator.prompt is False


def test_an_arena_file_of_your_own(tmp_path, cache_dir):
    room = yaml.safe_load(open(_arena_path()))
    room.update(x_max=500.0, geofence_margin_m=0.4, environment="a corridor",
                starts=[{"name": "A", "position": [400.0, 20.0]}])
    path = tmp_path / "lab.yaml"
    path.write_text(yaml.safe_dump(room))
    cfg = compose(["+experiment=arena_moth", "+setup=turtlebot3", f"hardware.arena={path}",
                   f"cache_dir={cache_dir}"])
    assert cfg.world.x_max == 500.0 and cfg.world.environment == "a corridor"
    assert cfg.episode.start.positions == [[400.0, 20.0]]
    assert cfg.episode.geofence_margin_m == 0.4


def test_a_start_outside_the_geofence_is_refused_at_startup(tmp_path, cache_dir):
    room = yaml.safe_load(open(_arena_path()))
    room["starts"] = [{"name": "S1", "position": [800.0, 0.0]}]  # 0.2 m from the wall
    path = tmp_path / "tight.yaml"
    path.write_text(yaml.safe_dump(room))
    with pytest.raises(ConfigError, match=r"outside the geofence, 0.25 m inside"):
        compose(["+experiment=arena_moth", "+setup=turtlebot3", f"hardware.arena={path}",
                 f"cache_dir={cache_dir}"])


def test_a_flipped_experiment_cannot_run_on_a_real_room(cache_dir):
    with pytest.raises(ConfigError, match=r"no field to mirror"):
        compose(["+experiment=flipped_moth", "+setup=turtlebot3", f"cache_dir={cache_dir}"])


@pytest.mark.parametrize("content, message", [
    (None, "no such file"),
    ("x_min: 0\n", "lacks x_max, y_min"),
    ("- just\n- a list\n", "expected a mapping"),
])
def test_a_missing_or_broken_arena_file_is_one_line(run_cli, tmp_path, content, message):
    path = tmp_path / "arena.yaml"
    if content is not None:
        path.write_text(content)
    rc, out, err = run_cli("+experiment=arena_moth", "+setup=turtlebot3",
                           f"hardware.arena={path}")
    assert rc == 2
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"oslkit: error: hardware.arena={path}")
    assert message in lines[0] and "Traceback" not in out + err


def _arena_path():
    from oslkit_plugins.turtlebot3.arena_file import CHECKOUT

    return CHECKOUT / "hardware" / "arena.yaml"
