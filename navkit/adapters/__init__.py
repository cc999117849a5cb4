"""navkit in other simulators: :mod:`navkit.adapters.navground` makes a navkit local planner
a navground behaviour (the optional extra ``navkit[navground]``), and
:mod:`navkit.adapters.irsim` drives ir-sim's robot with one (``navkit[irsim]``). The other direction,
navground's behaviours as navkit selectors, is the built-in plugin
``navkit_builtins.navground_selectors``."""
