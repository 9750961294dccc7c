site_name: sonine
site_description: Kinetic theory and fast DSMC of the homogeneous cooling state of granular gases
repo_name: sonine
docs_dir: docs
site_dir: site
strict: true
# The site must build and read offline: no web fonts, no CDN scripts (math is Unicode text).
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      accent: indigo

extra_css:
  - stylesheets/extra.css

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - Tutorial notebook: notebooks/tutorial.md
  - Physics: physics.md
  - Reproducing the paper: paper.md
  - How-to guides:
      - Resume a sweep: how-to/resume.md
      - Run on a Dask or SLURM cluster: how-to/cluster.md
      - Read a store into pandas: how-to/pandas.md
      - Choose N, cpp and replicas: how-to/precision.md
      - Cite the paper: how-to/cite.md
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md
      - Speed: reference/speed.md
      - Development: development.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight:
      anchor_linenums: false
      # sonine's output lines start with "#", which the console lexer takes for a root prompt
      extend_pygments_lang:
        - name: console
          lang: text
  - pymdownx.details
  - mkdocs-click

hooks:
  - docs_ext/mkdocs_hooks.py

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs_ext/griffe_sonine.py:NumpyDescriptions
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 3

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
