"""Every registered component passes its kind's executable contract (oslkit.testing)."""

from __future__ import annotations

import numpy as np
import pytest

from oslkit import testing
from oslkit.interfaces import Policy
from oslkit.plugins import make_plugin_manager
from oslkit.registry import Registry
from oslkit.types import WIND_RELATIVE, Decision

PIPELINE_KINDS = ("plume_source", "sensor", "encoder", "retriever", "llm_backend", "policy",
                  "actuator")
REGISTRY = Registry.from_plugin_manager(make_plugin_manager())
COMPONENTS = [(kind, reg.name) for kind in PIPELINE_KINDS for reg in REGISTRY.entries(kind)]


def check_one(session, kind: str, name: str) -> None:
    """Build one registered component with its default config and run its contract check."""
    reg = session.registry.get(kind, name)
    area = session.build("plume_source").area  # sensors and actuators read the plume source
    node = testing.contract_node(kind, name, reg.cls, session.cache_dir)
    component = session.build(f"contract.{kind}.{name}", kind, node)
    checks = {
        "plume_source": testing.check_plume_source,
        "sensor": lambda c: testing.check_sensor(c, area),
        "encoder": testing.check_encoder,
        "retriever": testing.check_retriever,
        "llm_backend": testing.check_llm_backend,
        "policy": testing.check_policy,
        "actuator": lambda c: testing.check_actuator(c, area),
    }
    try:
        checks[kind](component)
    finally:
        component.close()


def test_every_kind_has_a_registered_component():
    kinds = {kind for kind, _ in COMPONENTS}
    assert kinds == set(PIPELINE_KINDS)


@pytest.mark.parametrize("kind,name", COMPONENTS, ids=[f"{k}:{n}" for k, n in COMPONENTS])
def test_component_contract(make_session, kind, name):
    check_one(make_session(), kind, name)


def test_check_registered_covers_everything(make_session):
    checked = testing.check_registered(session=make_session())
    assert sorted(checked) == sorted(f"{k}:{n}" for k, n in COMPONENTS)


class OutOfRangePolicy(Policy):
    """Returns action 7, which the wind-relative action set does not have."""

    def decide(self, obs, encoded, retrieved):
        return Decision(np.full(obs.batch_size, 7, dtype=np.int64), WIND_RELATIVE)


class FloatActionPolicy(Policy):
    def decide(self, obs, encoded, retrieved):
        return Decision(np.zeros(obs.batch_size), WIND_RELATIVE)


class WholeBatchPolicy(Policy):
    """Ignores agent_ids: answers for the whole batch even when given a subset."""

    def reset(self, batch_size):
        self.n = batch_size

    def decide(self, obs, encoded, retrieved):
        return Decision(np.zeros(self.n, dtype=np.int64), WIND_RELATIVE)


@pytest.mark.parametrize("cls,words", [(OutOfRangePolicy, "outside the action set"),
                                       (FloatActionPolicy, "integers"),
                                       (WholeBatchPolicy, "subset")])
def test_policy_contract_catches_broken_policies(cls, words):
    """The contract check must be able to fail: broken policies are rejected with a reason."""
    from oslkit.interfaces import BuildContext

    policy = cls(cls.Config(), BuildContext(slot="policy", rng=np.random.default_rng(0)))
    policy.name = "broken"
    with pytest.raises(AssertionError, match=words):
        testing.check_policy(policy)
