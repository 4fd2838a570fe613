# The manual: `.venv/bin/mkdocs build --strict` (CI builds it so; a broken
# link, a missing page or image fails the build). `mkdocs serve` shows it
# while writing.
site_name: gazedrake
site_description: Task-driven gaze allocation for a two-armed humanoid, simulated on Drake.
docs_dir: docs
site_dir: site
strict: true

nav:
  - Home: index.md
  - Set-up: setup.md
  - Quickstart notebook: quickstart.md
  - Method: method.md
  - Premises: premises.md
  - Architecture: architecture.md
  - Studies: studies.md
  - Results: results.md
  - Speed: speed.md
  - Robustness contract: robustness.md
  - Running on a cluster: cluster.md
  - Gymnasium environment: gym.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false          # no web fonts fetched: the manual reads offline
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
