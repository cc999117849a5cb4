"""An example navkit plugin: the ``smooth_turning`` cost term and the ``damped_velocity``
predictor, each in its own plugin module, registered through the ``navkit`` entry-point
group (see pyproject.toml)."""

__version__ = "0.1.0"
