# The documentation site: make docs (mkdocs build --strict) writes it into reports/site/.
# Offline: no plugin or theme asset is fetched from the network (fonts off; the search
# plugin indexes locally), and pages link as files (use_directory_urls: false).
site_name: FK calibration workbook
docs_dir: docs
site_dir: reports/site
use_directory_urls: false
exclude_docs: |
  hooks.py
  examples/
hooks:
  - docs/hooks.py
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - toc.follow
plugins:
  - search
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Commands: commands.md
  - The pipeline: pipeline.md
  - Data formats: data.md
  - Models and auto: models.md
  - Results: results.md
  - ISO 9283 test: iso9283.md
  - Compensation: compensation.md
  - Batch and clusters: batch.md
  - Kinematics and robots: kinematics.md
  - Reliability and errors: reliability.md
  - Testing: testing.md
  - Benchmarks: benchmarks.md
