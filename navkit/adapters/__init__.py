"""navkit in other simulators: :mod:`navkit.adapters.navground` makes a navkit local planner
a navground behaviour (the optional extra ``navkit[navground]``). The other direction,
navground's behaviours as navkit selectors, is the built-in plugin
``navkit_builtins.navground_selectors``."""
