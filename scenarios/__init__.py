"""The scenario files shipped with navkit (package data of ``navkit_scenarios``)."""
