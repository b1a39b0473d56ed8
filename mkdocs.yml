site_name: robosched
site_description: Optimisation-first scheduling for teams of robots
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
theme:
  name: readthedocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions: [docs/griffe_shared.py]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Command-line tour: tour.md
  - Problem kinds and file formats: kinds.md
  - Results and the contract: results.md
  - Methods: methods.md
  - Which method when: which-method.md
  - Learned policies and training: training.md
  - Python API and custom formulations: python-api.md
  - Adding a method or a kind: extending.md
  - Execution and simulation: execution.md
  - Distributed sweeps: distributed.md
  - Benchmark studies:
      - Overview: studies/index.md
      - Temporal exact models: studies/temporal-exact.md
      - Temporal baselines: studies/temporal-baselines.md
      - Temporal learned policy: studies/temporal-gnn.md
      - Temporal local search (gnn+ls): studies/temporal-local-search.md
      - Distilled narrow policy: studies/temporal-distilled.md
      - Temporal rollout speed: studies/temporal-rollout-speed.md
      - Temporal MILP with the GNN start: studies/temporal-milp-start.md
      - Temporal at scale: studies/temporal-scale.md
      - Temporal bounds at warehouse scale: studies/temporal-bounds.md
      - Temporal sparse core: studies/temporal-sparse-core.md
      - Temporal neighbourhood search (cpsat-lns): studies/temporal-lns.md
      - Learned start and steering for cpsat-lns (dispatch+lns): studies/temporal-lns-learned.md
      - Learned temporal dispatcher: studies/temporal-dispatch.md
      - Temporal methods at warehouse scale: studies/temporal-warehouse.md
      - Coalition exact models: studies/coalition-exact.md
      - Coalition methods at fleet scale: studies/coalition-fleet.md
      - DBGM protocol: studies/dbgm.md
      - Transport exact models: studies/transport-exact.md
      - Classic job shops: studies/transport-classic.md
      - Taillard against the learned anchors: studies/transport-taillard.md
      - Transport DQN: studies/transport-dqn.md
      - Size-agnostic transport policy: studies/transport-hopnet.md
      - Large robot cells: studies/transport-cells.md
      - Execution under disturbances: studies/execution-robustness.md
      - Distributed throughput: studies/distributed-throughput.md
      - Time limits: studies/time-limits.md
  - API reference: reference.md
  - Module map: module-map.md
