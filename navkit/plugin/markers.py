"""The marker plugins use to implement navkit's hooks: ``@navkit.plugin.hookimpl`` (also ``@navkit.hookimpl``)."""

import pluggy

PROJECT_NAME = "navkit"

hookimpl = pluggy.HookimplMarker(PROJECT_NAME)
