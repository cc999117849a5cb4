# The documentation site, from the checkout: .venv/bin/mkdocs build --strict (into out/site/),
# or .venv/bin/mkdocs serve to preview. Needs the docs extra (.venv/bin/pip install -e ".[docs]"):
# the reference pages are generated from navkit, so the mkdocs that builds them is the one
# installed beside navkit (docs/_hooks/reference.py says so if it is not).
site_name: navkit
site_description: Local robot navigation among moving obstacles
docs_dir: docs
site_dir: out/site
# Material, with a grid wider than its default (docs/stylesheets/site.css): the content
# column holds the CLI reference's default column and 100-character TOML lines unclipped.
theme:
  name: material
  features:
    - navigation.sections
    - toc.integrate
    - navigation.top
    - content.code.copy
extra_css:
  - stylesheets/site.css

# The reference pages (reference/*.md) and the home page (the README) are generated when
# the site builds; docs/_hooks/reference.py says how.
hooks:
  - docs/_hooks/reference.py

# The data and run folders behind the results pages stay in the repository, not the site;
# the figures the pages show and the sweep specs they link are kept.
exclude_docs: |
  /_hooks/
  /architecture/**
  /benchmarks/**
  /contingency/**
  /examples/**
  /navground/**
  /noise/**
  /planners/**
  /people/**
  /prediction/**
  /reliability/**
  /reproduction/**
  /sensitivity/**
  !*.png
  !/benchmarks/crowdnav.md
  !/sensitivity/*.toml
  !/contingency/*.toml

# Every problem with a link is a warning, which --strict makes an error.
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  # Anchors as GitHub makes them (navkit.cli.reference.slug), so that a link between pages
  # works there and here: docs/_hooks/reference.py sets the toc's slugify, so that this file
  # loads even where navkit cannot be imported and the hook can say what to do.
  - toc:
      permalink: true
  - tables
  - fenced_code

nav:
  - Getting started: index.md
  - Guides:
      - Architecture: architecture.md
      - Composition files: configuration.md
      - Scenario files and the simulator: scenarios.md
      - Writing a plugin: plugin-guide.md
      - Parameter sweeps: sweeps.md
      - Gymnasium environment: gym.md
      - navground and ir-sim: navground.md
  - Reference:
      - Command line: reference/cli.md
      - Hooks: hooks.md
      - Hook specifications: reference/hooks.md
      - Component kinds: reference/components.md
      - Output formats: formats.md
      - Figures for a paper: paper-figures.md
  - Reproduction and results:
      - Reproducing Hahn 2025: reproduction.md
      - Paper notes: paper-notes.md
      - DWA and MPPI: planners.md
      - Sensitivity to the weights: sensitivity.md
      - Tracker noise: noise.md
      - Never at fault, never frozen: contingency.md
      - Pedestrian prediction: prediction.md
      - Among people: people.md
      - Benchmarks: benchmarks.md
      - CrowdNav's circle crossing: benchmarks/crowdnav.md
      - Memory: memory.md
      - Reliability: reliability.md
