# The documentation site: `make docs` builds it into site/ (with --strict, as CI does), `make docs-serve`
# serves it at http://127.0.0.1:8000. The reference pages are generated from the code at build time
# (sitl_iasmc/docgen: the parser, the parameter specs, the metric fields), never written by hand.
site_name: sitl-iasmc
site_description: A MAVLink software-in-the-loop bridge for adaptive and sliding-mode attitude control
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}
hooks:
  - sitl_iasmc/docgen/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Reproduce the paper: tutorials/paper.md
      - The bridge and a ground station: tutorials/bridge.md
      - Faults on the link: tutorials/faults.md
      - Many flights at once (the fleet): tutorials/fleet.md
      - Sweeps on Dask: tutorials/sweeps.md
      - Tuning: tutorials/tuning.md
      - Robustness and margins: tutorials/robustness.md
      - Your own controller: tutorials/your-controller.md
      - Other flight stacks: tutorials/flight-stacks.md
      - Docker: tutorials/docker.md
      - With the tools you already use: tutorials/tools.md
  - Reference:
      - Commands: reference/commands.md
      - Parameters: reference/parameters.md
      - Output files: reference/outputs.md
      - Figures: reference/figures.md
      - Writing a controller or estimator: controllers.md
  - Explanation:
      - Architecture: architecture.md
      - The code, folder by folder: explanation/layout.md
      - The paper's open choices: explanation/open-choices.md
      - Reliability of the link: explanation/reliability.md
      - Performance: explanation/performance.md
      - Reproducibility: explanation/reproducibility.md
