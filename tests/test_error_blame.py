"""Errors blame whoever made the mistake: a caller whose ticks go back in time gets a
NavkitError about its own call, not a plugin error from the predictor; a component that
calls sys.exit is named, instead of ending the process silently."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
import pytest

import navkit
from navkit.components import CostTerm
from navkit.composition import composition_from_table
from navkit.errors import NavkitError, PluginError


def test_a_tick_before_the_previous_one_blames_the_caller(registry):
    planner = navkit.build_local_planner("enhanced", registry=registry)
    state = navkit.RobotState(0.0, 0.0, 0.0, 0.5, 0.0)
    planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=1.0))
    with pytest.raises(NavkitError, match=r"plan: now_s = 0.5 s is before the previous tick's 1.0 s: .*call reset\(\)") as info:
        planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5))
    assert not isinstance(info.value, PluginError)
    planner.reset()  # a new episode may start at any time
    planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5))
    planner.plan(state, (5.0, 0.0), navkit.observations([[2.0, 0.5]], 0.15, time_s=0.5))  # the same instant again is allowed


@dataclass(frozen=True)
class Exiting(CostTerm):
    name = "exiting"

    def cost(self, context):
        sys.exit(3)


def test_a_component_that_calls_sys_exit_is_named(registry):
    local = navkit.ComponentRegistry()
    for info in registry:
        local.add(info.kind, info.target, info.plugin, info.distribution)
    local.add("cost_term", Exiting, "rogue-plugin", None)
    table = {"predictor": {"name": "static"}, "planner": {"name": "dwa"}, "cost_terms": [{"name": "exiting", "weight": 1.0}]}
    planner = navkit.LocalPlanner(composition_from_table(table, local), local, navkit.RobotLimits(), 0.1)
    with pytest.raises(PluginError, match=r"cost term 'exiting' \(plugin 'rogue-plugin'\) called sys.exit\(3\) in cost at t=0.000 s"):
        planner.plan(navkit.RobotState(0.0, 0.0, 0.0), (5.0, 0.0), navkit.observations(np.zeros((0, 2)), 0.15, time_s=0.0))
