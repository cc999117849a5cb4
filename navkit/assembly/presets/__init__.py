"""Planner compositions shipped with navkit (package data): ``conventional`` and ``enhanced``."""
