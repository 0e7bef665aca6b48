site_name: hovercraft-jax
site_description: Monte Carlo robustness analysis of the discrete-input RC-hovercraft tracking law of Chaos et al. (2013)
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  # the site works offline (file://, no network): system fonts, no web fonts
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    - scheme: default

extra:
  generator: false

# docs/hooks/pages.py adds the pages docs/hooks/reference.py writes: the command, study-file and output references from the code and
# the committed results, and serves the committed figures and reports
hooks:
  - docs/hooks/pages.py
  # runs every tutorial (two at a time) before mkdocs-jupyter renders the executed notebooks
  - docs/hooks/tutorials.py

exclude_docs: |
  hooks/

plugins:
  - search
  - mkdocs-jupyter:
      # the notebooks docs/hooks/tutorials.py executed from docs/tutorials/*.py
      include: ["tutorials/*.ipynb"]
      execute: false
      allow_errors: false
      # every build runs every tutorial cell: a cached notebook would hide a broken command
      cache: false
      include_source: true
      remove_tag_config:
        remove_cell_tags: [remove_cell]
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details

nav:
  - Home: index.md
  - Tutorials:
      - Your first study: tutorials/first_study.py
      - The paper, claim by claim: tutorials/the_paper.py
      - Your own craft: tutorials/own_craft.py
      - How bad can it get: tutorials/how_bad.py
  - How-to guides:
      - Waypoints, CSV and Python trajectories: how-to/trajectories.md
      - Plant, model and fan lag: how-to/plant-model.md
      - Resume, verify and run folders: how-to/run-folders.md
      - Several processes: how-to/processes.md
      - A Dask cluster: how-to/cluster.md
      - Reading results from Python: how-to/python-results.md
      - Write your own controller: how-to/own-controller.md
      - A certified ultimate bound: how-to/certify.md
  - Reference:
      - Commands: reference/cli.md
      - Study file keys: reference/study-file.md
      - Study-file guide: reference/study-guide.md
      - Output files: reference/outputs.md
      - Python API: reference/api.md
      - HTML reports: reference/reports.md
  - Explanation:
      - The model: model.md
      - The statistics: explanation/statistics.md
      - Theorem 6 and its verdicts: explanation/theorem6.md
      - The committed Theorem 6 report: results/theorem6/theorem6.md
      - The committed results: explanation/results.md
      - Performance: explanation/performance.md
      - Benchmark tables: explanation/benchmarks.md
      - Benchmark notes: explanation/benchmark-notes.md
      - Architecture: explanation/architecture.md
