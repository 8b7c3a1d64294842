"""The recorder's parameter collector asks again when a node's answer never came."""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace
from typing import Any, ClassVar

import pytest

from hoist_rig_sim.nodes import _parameter_collector
from hoist_rig_sim.nodes._parameter_collector import ParameterCollector


class Future:
    def __init__(self, result: Any) -> None:
        self._result = result

    def result(self) -> Any:
        return self._result


class LosingClient:
    """A parameter client whose first list request is never answered (a lost reply)."""

    lists: ClassVar[list[str]] = []

    def __init__(self, node: object, name: str) -> None:
        self.name = name

    def services_are_ready(self) -> bool:
        return True

    def list_parameters(self, callback: Callable[[Future], None]) -> None:
        LosingClient.lists.append(self.name)
        if LosingClient.lists.count(self.name) > 1:
            callback(Future(SimpleNamespace(result=SimpleNamespace(names=['b', 'a']))))

    def get_parameters(self, names: list[str], callback: Callable[[Future], None]) -> None:
        values = [SimpleNamespace(type=2, integer_value=len(n)) for n in names]
        callback(Future(SimpleNamespace(values=values)))


def test_a_lost_answer_is_asked_for_again_after_the_retry_periods(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(_parameter_collector, 'AsyncParameterClient', LosingClient)
    monkeypatch.setattr(_parameter_collector, 'parameter_value_to_python', lambda v: v)
    LosingClient.lists = []
    stored: dict[str, dict[str, object]] = {}
    collector = ParameterCollector(object(), stored.__setitem__)  # type: ignore[arg-type]
    for _ in range(ParameterCollector.RETRY_PERIODS + 1):
        collector.visit('/lab1/vfd_controller')
    assert LosingClient.lists == ['/lab1/vfd_controller']  # waiting for the first answer
    collector.visit('/lab1/vfd_controller')
    assert LosingClient.lists == ['/lab1/vfd_controller'] * 2
    assert list(stored) == ['/lab1/vfd_controller']
    assert sorted(stored['/lab1/vfd_controller']) == ['a', 'b']
    for _ in range(10):
        collector.visit('/lab1/vfd_controller')
    assert len(LosingClient.lists) == 2  # answered: never asked again
