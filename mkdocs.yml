site_name: sonine
site_description: Kinetic theory and fast DSMC of the homogeneous cooling state of granular gases
repo_name: sonine
docs_dir: docs
site_dir: site
strict: true
# The site must build and read offline, also opened from the file system (file://):
# page links end in .html, no web fonts, no CDN scripts. MathJax is served from the site itself
# (docs_ext/mkdocs_hooks.py). The search needs a Web Worker, which a file:// page cannot start:
# there the search box is hidden (docs/javascripts/file-protocol.js); `make docs-serve` has it.
use_directory_urls: false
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
  - notebooks/notebook.css

extra_javascript:
  - javascripts/file-protocol.js
  - javascripts/mathjax-config.js
  - javascripts/mathjax/tex-svg-full.js

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - Tutorial notebook: notebooks/tutorial.md
  - Physics: physics.md
  - Error bars: errors.md
  - Reproducing the paper: paper.md
  - Gallery: gallery.md
  - How-to guides:
      - Follow a gas in time: how-to/evolve.md
      - Sweep rough particles and the parallel backend: how-to/rough.md
      - Resume a sweep: how-to/resume.md
      - Run on a Dask or SLURM cluster: how-to/cluster.md
      - Read a store into pandas: how-to/pandas.md
      - Choose N, cpp and replicas: how-to/precision.md
      - Cite sonine and the paper: how-to/cite.md
  - Reference:
      - Python API:
          - Overview: reference/api.md
          - "DSMC: simulate": reference/api/simulate.md
          - "DSMC: transients": reference/api/transient.md
          - Collision models and drives: reference/api/models.md
          - DSMC internals: reference/api/dsmc.md
          - "Theory: predictions": reference/api/theory-predictions.md
          - "Theory: the Sonine hierarchy": reference/api/theory-hierarchy.md
          - "Theory: Sonine polynomials": reference/api/theory-polynomials.md
          - "Theory: collisional moments": reference/api/theory-collision.md
          - "Theory: homogeneous states": reference/api/theory-states.md
          - "Theory: in time": reference/api/theory-time.md
          - "Theory: viscoelastic and rough particles": reference/api/theory-models.md
          - "Theory: the exact Boltzmann solver": reference/api/theory-boltzmann.md
          - Sweeps and the results store: reference/api/sweep.md
          - Analysis of the velocity distribution: reference/api/analysis.md
          - Statistics: reference/api/stats.md
          - Report and figures: reference/api/report.md
          - Solution cache: reference/api/cache.md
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
  - pymdownx.tabbed:
      alternate_style: true
  - pymdownx.arithmatex:
      generic: true
  - mkdocs-click

hooks:
  - docs_ext/mkdocs_hooks.py
  - docs_ext/cli_reference.py
  # docs/notebooks/*.md run at build time: outputs on the page, the executed .ipynb beside it
  - docs_ext/notebooks.py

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
