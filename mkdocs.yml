# The documentation site: `make docs` builds it into site/ with `mkdocs build --strict`
# (every warning is an error). The pages are docs/*.md; the figure tables are files of their
# own under docs/results/, each naming the command that writes it, included by the pages.
site_name: cosearch
site_description: Behaviour-tree missions for a bottom-camera quadcopter that searches indoor spaces with a ground service robot.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false                   # no web fonts: the site reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

# The table files are included into pages, not pages themselves.
exclude_docs: |
  results/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:          # --8<-- "results/x.md" (docs/) or "mission/configs/default.yaml" (the repo)
      base_path: [docs, .]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are prose with `code`, not Google or NumPy sections: shown as
            # Markdown, unparsed.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: quickstart.md
  - User guide:
      - Missions and patterns: missions.md
      - Built-in nodes and scripting: nodes.md
      - Your own leaves: leaves.md
      - Statecharts: statecharts.md
      - The Python API: python-api.md
      - Logs and replay: logs.md
      - Foxglove: foxglove.md
      - Groot2: groot2.md
      - Sweeps: sweeps.md
      - The object search: object-search.md
      - Real drones, step by step: real-drones.md
      - Faults and bad input: faults.md
      - The simulator: simulator.md
      - Command line: cli.md
  - Results:
      - The paper's experiments and more: RESULTS.md
      - Benchmarks: benchmarks.md
  - Architecture: ARCHITECTURE.md
  - API reference:
      - reference/index.md
      - mission.api: reference/mission.api.md
      - mission.missions: reference/mission.missions.md
      - mission.testing: reference/mission.testing.md
      - behaviours: reference/behaviours.md
      - control: reference/control.md
      - perception: reference/perception.md
      - logs.reader: reference/logs.reader.md
      - mission.groot2: reference/mission.groot2.md
