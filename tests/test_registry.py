"""The plugin manager and the registry: what a plugin author (or a user) can get wrong."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit import hookimpl
from oslkit.app import compose
from oslkit.errors import DuplicateComponentError, PluginError, UnknownComponentError
from oslkit.interfaces import Policy
from oslkit.plugins import make_plugin_manager
from oslkit.registry import Registry, hook_name
from oslkit.types import WIND_RELATIVE, Decision


class SpiralPolicy(Policy):
    def decide(self, obs, encoded, retrieved):
        return Decision(np.ones(obs.batch_size, dtype=np.int64), WIND_RELATIVE)


class OtherSpiralPolicy(SpiralPolicy):
    pass


class AbstractPolicy(Policy):
    """Forgets to implement decide()."""


class NotAPolicy:
    """Has a decide() but does not derive from oslkit.interfaces.Policy."""

    def decide(self, obs, encoded, retrieved):
        return None


def test_hook_names():
    assert hook_name("policy") == "register_policies"
    assert hook_name("plume_source") == "register_plume_sources"
    assert hook_name("sensor") == "register_sensors"


def test_unknown_name_lists_installed_options():
    registry = Registry.from_plugin_manager(make_plugin_manager())
    with pytest.raises(UnknownComponentError) as info:
        registry.get("policy", "mothh")
    message = str(info.value)
    assert "'mothh'" in message
    for name in registry.names("policy"):
        assert name in message
    assert "moth" in registry.names("policy")


def test_unknown_name_in_a_composed_config(cache_dir):
    """A config that names an uninstalled component by its ``name`` key fails when composed."""
    with pytest.raises(UnknownComponentError, match=r"no policy named 'test_spiral'.*moth"):
        compose([f"cache_dir={cache_dir}", "policy.name=test_spiral"])


def test_duplicate_name_from_two_plugins_names_both(fake_plugin):
    a = fake_plugin("spiral_a", {"policy": {"test_spiral": SpiralPolicy}})
    b = fake_plugin("spiral_b", {"policy": {"test_spiral": OtherSpiralPolicy}})
    pm = make_plugin_manager(load_entry_points=True, plugins=[a, b])
    with pytest.raises(DuplicateComponentError) as info:
        Registry.from_plugin_manager(pm)
    message = str(info.value)
    assert "'test_spiral'" in message and "spiral_a" in message and "spiral_b" in message


def test_duplicate_of_a_first_party_name_names_its_distribution(fake_plugin):
    pm = make_plugin_manager(plugins=[fake_plugin("my_moth", {"policy": {"moth": SpiralPolicy}})])
    with pytest.raises(DuplicateComponentError) as info:
        Registry.from_plugin_manager(pm)
    message = str(info.value)
    assert "my_moth" in message and "'moth'" in message and "oslkit 0.1.0" in message


def test_plugin_registered_in_code_is_usable(fake_plugin):
    spiral = fake_plugin("spiral_plugin", {"policy": {"test_spiral": SpiralPolicy}})
    pm = make_plugin_manager(plugins=[spiral])
    registry = Registry.from_plugin_manager(pm)
    reg = registry.get("policy", "test_spiral")
    assert reg.cls is SpiralPolicy and reg.plugin == "spiral_plugin"
    assert {"moth", "test_spiral"} <= set(registry.names("policy"))


class MisspeltHookPlugin:
    @hookimpl
    def register_polices(self, register):  # sic: the hook is register_policies
        register("test_spiral", SpiralPolicy)


def test_misspelt_hook_is_rejected():
    with pytest.raises(PluginError) as info:
        make_plugin_manager(load_entry_points=False, plugins=[MisspeltHookPlugin()])
    assert "register_polices" in str(info.value)


@pytest.mark.parametrize("cls,words", [
    (NotAPolicy, "must be a subclass of oslkit.interfaces.Policy"),
    (AbstractPolicy, "does not implement decide"),
    (42, "must be a subclass"),
])
def test_invalid_class_is_rejected(fake_plugin, cls, words):
    pm = make_plugin_manager(load_entry_points=False,
                             plugins=[fake_plugin("bad", {"policy": {"bad_policy": cls}})])
    with pytest.raises(PluginError, match=words) as info:
        Registry.from_plugin_manager(pm)
    assert "bad" in str(info.value) and "register_policies" in str(info.value)


@pytest.mark.parametrize("name", ["Zigzag", "zig-zag", "1zig", ""])
def test_invalid_name_is_rejected(fake_plugin, name):
    pm = make_plugin_manager(load_entry_points=False,
                             plugins=[fake_plugin("bad", {"policy": {name: SpiralPolicy}})])
    with pytest.raises(PluginError, match="is not allowed"):
        Registry.from_plugin_manager(pm)


def test_each_call_gives_a_fresh_manager(fake_plugin):
    spiral = fake_plugin("spiral_plugin", {"policy": {"test_spiral": SpiralPolicy}})
    first = make_plugin_manager(plugins=[spiral])
    second = make_plugin_manager()
    assert first is not second
    assert first.get_plugin("spiral_plugin") is not None
    assert second.get_plugin("spiral_plugin") is None
    assert "test_spiral" not in Registry.from_plugin_manager(second).names("policy")
    assert "test_spiral" in Registry.from_plugin_manager(first).names("policy")


def test_entry_points_can_be_left_out():
    pm = make_plugin_manager(load_entry_points=False)
    assert Registry.from_plugin_manager(pm).names("policy") == []
    pm = make_plugin_manager(disabled=["moth"])
    assert "moth" not in Registry.from_plugin_manager(pm).names("policy")


# ----------------------------------------------------------------------------- the listing
class _Watcher:
    """A plugin object with observer and veto hooks only (pluggy names it after ``__name__``)."""

    __name__ = "test_watcher"

    @hookimpl
    def on_episode_end(self, results):
        pass

    @hookimpl
    def on_run_start(self, run):
        pass

    @hookimpl
    def override_command(self, observation, command):
        return None


class _Idle:
    """A plugin object that implements no hook at all."""

    __name__ = "test_idle"


def test_plugin_hooks_sorts_each_plugins_hooks(fake_plugin):
    from oslkit.plugins import hook_sort, plugin_hooks

    spiral = fake_plugin("test_spiral_plugin", {"policy": {"test_spiral": SpiralPolicy}})
    pm = make_plugin_manager(load_entry_points=False, plugins=[spiral, _Watcher(), _Idle()])
    got = {p.name: p for p in plugin_hooks(pm)}
    assert sorted(got) == ["test_idle", "test_spiral_plugin", "test_watcher"]
    watcher = got["test_watcher"]
    # in hookspec order (on_run_start before on_episode_end), not the order of definition
    assert (watcher.registration, watcher.observer, watcher.veto) == (
        (), ("on_run_start", "on_episode_end"), ("override_command",))
    assert watcher.runtime == ("on_run_start", "on_episode_end", "override_command")
    assert watcher.distribution is None  # registered in code, not from a distribution
    assert got["test_spiral_plugin"].registration == ("register_policies",)
    assert got["test_spiral_plugin"].runtime == () and got["test_idle"].hooks == ()
    assert [hook_sort(h) for h in ("register_commands", "on_step_end", "override_command")] == [
        "registration", "observer", "veto"]
    # an installed (entry-point) plugin carries its distribution; a disabled one is not loaded
    pm = make_plugin_manager(disabled=["dqn"])
    moth = {p.name: p for p in plugin_hooks(pm)}["moth"]
    assert (moth.distribution, moth.registration) == ("oslkit", ("register_policies",))
    assert "dqn" not in {p.name for p in plugin_hooks(pm)}


def test_the_listing_shows_plugins_that_only_implement_hooks(fake_plugin):
    import io

    from oslkit.cli import plugins_command

    spiral = fake_plugin("test_spiral_plugin", {"policy": {"test_spiral": SpiralPolicy}})
    pm = make_plugin_manager(plugins=[spiral, _Watcher(), _Idle()], disabled=["dqn"])
    out = io.StringIO()
    assert plugins_command([], pm=pm, out=out) == 0
    lines = out.getvalue().splitlines()
    rows = {ln.split()[0]: ln for ln in lines if ln.startswith("test_")}
    assert rows["test_watcher"].split(None, 1)[1] == (
        "(registered in code)  in every run: on_run_start, on_episode_end, override_command (veto)")
    assert rows["test_spiral_plugin"].endswith("policy: test_spiral")
    assert rows["test_idle"].endswith("(implements no hooks)")
    assert any(ln.startswith("moth ") and "oslkit " in ln for ln in lines)
    hooks = out.getvalue().split("Hooks each plugin implements", 1)[1].split("By kind:")[0]
    assert "  test_watcher:  " in hooks and (
        "observer: on_run_start, on_episode_end; veto: override_command") in hooks
    assert "test_spiral_plugin:" in hooks and "registration: register_policies" in hooks
    assert "In every run: test_watcher\n" in hooks
    assert "  dqn:" not in hooks, "a disabled plugin implements nothing"
    # --kind lists the plugins of that kind only
    out = io.StringIO()
    assert plugins_command(["--kind", "policy"], pm=pm, out=out) == 0
    assert "test_spiral_plugin" in out.getvalue() and "test_watcher" not in out.getvalue()
