"""The marker plugins use to implement navkit's hooks: ``@navkit.hookimpl``."""

import pluggy

PROJECT_NAME = "navkit"

hookimpl = pluggy.HookimplMarker(PROJECT_NAME)
