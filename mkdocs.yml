site_name: rasec-opt
site_description: Energy-constrained active palpation planning
docs_dir: docs
exclude_docs: |
  *.py
site_dir: site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Results: results.md
  - Solvers: solvers.md
  - The planner: planner.md
  - Problem and preset files: formats.md
  - JSON outputs: json.md
  - Real sensor readings: sensors.md
  - 'Outlier screening: the measurements': outliers.md
  - Guarantees: guarantees.md
  - Speed: speed.md
  - API reference: api.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
