# The user guide: `make docs` builds it into site/ (strict: a broken link, a missing page or
# an unresolved reference fails the build). The reference pages are generated from the code
# at build time by docs/hooks/reference.py; nothing is downloaded while building.
site_name: pnac_ros
site_description: Safe online tuning of controller gains with Projected Natural Actor-Critic, for ROS 2 Jazzy
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/reference.py
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/plain_docstrings.py:PlainDocstrings
            show_root_heading: false
            show_source: false
            show_if_no_docstring: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            heading_level: 2
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tuning the built-in tasks: tuning.md
  - Certified deployment: deployment.md
  - Tuning your own robot: own-robot.md
  - The safety model: safety.md
  - Bags: bags.md
  - Live views: live-views.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - The core library: core.md
  - Architecture: architecture.md
  - Contributing: contributing.md
  - Reference:
      - Parameters: reference/parameters.md
      - Topics: reference/topics.md
      - Import map: reference/imports.md
      - Core API: reference/api/index.md
