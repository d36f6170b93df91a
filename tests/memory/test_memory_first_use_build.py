"""The first-use build of a memory (``retriever.build_if_missing``) says what it builds from:
the teacher, the plume source, the setup and map, and the episodes, as the build's own composed
config has them (the arena memory is built in the arena by ``moth_alternate``, not by the moth
teacher on the original map that the default build uses)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from oslkit.app import compose
from oslkit.errors import ConfigError
from oslkit_plugins.memory.catalog import build_files, build_record
from oslkit_plugins.memory.retriever import (QdrantConfig, build_command, build_memory_folder,
                                             describe_build)

#: two short episodes of the counter-turning moth in the wind tunnel
TINY_BUILD = ["policy=moth_alternate", "episode.trials=2", "episode.time_limit_s=10"]


def _build_argv(experiment: str, tmp_path: Path, cache_dir: Path) -> list[str]:
    """The build command of ``experiment``'s retriever, as its first run would start it."""
    cfg = OmegaConf.to_container(compose([f"+experiment={experiment}", f"cache_dir={cache_dir}"]),
                                 resolve=True)
    overrides = cfg["retriever"]["build_overrides"]
    config = QdrantConfig(path=str(tmp_path / "memory"), embedder="hashing",
                          build_if_missing=True, build_overrides=overrides)
    files = build_files(tmp_path / "memory")
    return build_command(config, files.building, files.log_dir, cache_dir)


@pytest.mark.parametrize("experiment, built_from", [
    ("arena_3shot", "the moth_alternate teacher on plume source arena (setup arena, original map), "
                    "20 episodes"),
    ("flipped_3shot", "the moth teacher on plume source windtunnel (original map), 20 episodes"),
])
def test_the_build_is_described_from_its_own_config(experiment, built_from, tmp_path, cache_dir):
    assert describe_build(_build_argv(experiment, tmp_path, cache_dir)) == built_from
    assert not (tmp_path / "memory").exists(), "describing a build must not build"


def test_the_first_use_build_logs_what_it_builds_from(tmp_path, cache_dir, caplog):
    path = tmp_path / "memory" / "tiny"
    config = QdrantConfig(path=str(path), embedder="hashing", build_if_missing=True,
                          build_overrides=TINY_BUILD)
    with caplog.at_level(logging.INFO, logger="oslkit.memory"):
        build_memory_folder(path, config, cache_dir)
    messages = [r.getMessage() for r in caplog.records if r.name == "oslkit.memory"]
    log_dir = build_files(path).log_dir
    assert messages[0] == (f"no memory in {path} yet: building it from the moth_alternate teacher "
                           f"on plume source windtunnel (original map), 2 episodes; log in "
                           f"{log_dir}"), messages
    assert messages[1].startswith(f"built the memory {path} in "), messages
    assert (path / "meta.json").is_file()
    # the same provenance as the memory listing reads from the build log afterwards
    assert build_record(path).built_from == "build_memory: windtunnel, moth_alternate, 2 episodes"


def test_a_build_that_cannot_compose_names_its_overrides(tmp_path, cache_dir, caplog):
    path = tmp_path / "memory" / "bad"
    config = QdrantConfig(path=str(path), embedder="hashing", build_if_missing=True,
                          build_overrides=["policy=no_such_teacher"])
    with caplog.at_level(logging.INFO, logger="oslkit.memory"), \
            pytest.raises(ConfigError, match="building the memory .* failed"):
        build_memory_folder(path, config, cache_dir)
    first = next(r.getMessage() for r in caplog.records if "yet: building it" in r.getMessage())
    assert ("building it from `+experiment=build_memory task.collection=experiences "
            "task.embedder=hashing policy=no_such_teacher`") in first, first
    assert not path.exists()
