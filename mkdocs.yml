# `make docs` builds this site into site/ with `mkdocs build --strict`.
# README.md is the front page; the pages are docs/**/*.md; docs/hooks.py writes the
# task-file and command-line references (docs/reference_gen.py) into their pages.
site_name: ftp — fault-tolerant trajectory planning
site_description: Fault-tolerant trajectory planning for redundant robot arms (Paredis & Khosla, 1996)
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
  __pycache__/
hooks:
  - docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_roles.py:ReSTRoles
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
nav:
  - Home: index.md
  - Tutorials:
      - The planar example: tutorials/planar.md
      - The RMMS on a table: tutorials/rmms.md
      - Your own arm: tutorials/own-arm.md
      - A sweep: tutorials/sweep.md
      - Export to a controller: tutorials/export.md
  - Guide:
      - The command line: guide/command-line.md
      - Python API: guide/python-api.md
      - Seeing it: guide/viewer.md
      - Why a task has no solution: guide/why-none.md
      - How it works: guide/how-it-works.md
      - Redundancy two: guide/redundancy-two.md
      - The sampled method: guide/sampled.md
      - Against the baselines: comparison.md
      - Speed: guide/speed.md
      - Benchmarks: guide/benchmarks.md
      - Tests: guide/tests.md
  - Reference:
      - Task files: reference/task-file.md
      - Command line: reference/cli.md
      - API:
          - ftp: reference/api/index.md
          - Tasks and settings: reference/api/task.md
          - Planning: reference/api/planning.md
          - Execution and verification: reference/api/execution.md
          - Results: reference/api/results.md
          - Robots: reference/api/model.md
          - Studies: reference/api/study.md
          - Baselines and figures: reference/api/baselines.md
          - The basics: reference/api/basics.md
          - Errors: reference/api/exceptions.md
