# The documentation site: `mkdocs serve` to read it locally, `mkdocs build --strict` in CI.
# Nothing is fetched at build time: no remote fonts, no inventories, no CDN scripts.
site_name: torchsym
site_description: Active learning of grounded relational symbols for robots, in PyTorch
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py
  __pycache__/

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight
    - search.suggest
    - toc.follow

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            preload_modules: [scenegen, kinematics, torchsym]
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
            docstring_section_style: table

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Packages:
      - torchsym: torchsym.md
      - torchsym.symbols: guide/symbols.md
      - torchsym.models: guide/models.md
      - torchsym.acquisition: guide/acquisition.md
      - torchsym.active: guide/active.md
      - torchsym.teach: guide/teach.md
      - torchsym.relational: relational.md
      - torchsym.cleanup: guide/cleanup.md
      - torchsym.testing: guide/testing.md
      - scenegen: scenegen.md
      - kinematics: kinematics.md
  - Plug-in guide:
      - plugins/index.md
      - BoTorch: plugins/botorch.md
      - scikit-activeml: plugins/skactiveml.md
  - Experiments:
      - experiments.md
      - Global vs local: results/global-vs-local.md
      - Cold start: results/cold-start.md
      - Questions per build: results/questions-per-build/table.md
  - Performance: performance.md
  - Reliability: reliability.md
  - Examples:
      - examples/index.md
      - examples/botorch_loop.md
      - examples/learn_a_symbol.md
      - examples/plugin_global_criterion.md
      - examples/regrasp.md
      - examples/robot_builds_a_scene.md
      - examples/sample_and_check.md
      - examples/skactiveml_loop.md
      - examples/symbolic_state.md
  - API reference:
      - reference/index.md
      - torchsym: reference/torchsym.md
      - torchsym.cli: reference/torchsym.cli.md
      - torchsym.symbols: reference/torchsym.symbols.md
      - torchsym.models: reference/torchsym.models.md
      - torchsym.acquisition: reference/torchsym.acquisition.md
      - torchsym.active: reference/torchsym.active.md
      - torchsym.teach: reference/torchsym.teach.md
      - torchsym.relational: reference/torchsym.relational.md
      - torchsym.cleanup: reference/torchsym.cleanup.md
      - torchsym.experiments: reference/torchsym.experiments.md
      - torchsym.testing: reference/torchsym.testing.md
      - torchsym.integrations: reference/torchsym.integrations.md
      - scenegen: reference/scenegen.md
      - scenegen.samplers: reference/scenegen.samplers.md
      - kinematics: reference/kinematics.md
