site_name: jkr_jax
site_description: Effective adhesion of elastomer contacts from their creep function, in JAX
repo_name: jkr_jax
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started:
      - Command line: command-line.md
      - In Python: python.md
  - How-to:
      - A JKR cycle: how-to/jkr-cycle.md
      - Fits and their bands: how-to/fit.md
      - Rheometer to adhesion: how-to/rheometer.md
      - The theories side by side: how-to/theories.md
  - Notebooks:
      - The paper's figures: notebooks/paper_figures.ipynb
      - Raw JKR records to a spectrum: notebooks/inverse_fit.ipynb
      - JKR cycles: notebooks/jkr_cycle.ipynb
      - Fitting raw JKR cycles: notebooks/cycle_fit.ipynb
      - Rheometer to adhesion: notebooks/rheometer_to_adhesion.ipynb
      - Crack-tip theories: notebooks/theories.ipynb
  - Theory: theory.md
  - API reference:
      - Creep models and zones: api/models.md
      - Effective adhesion: api/adhesion.md
      - Contact and the JKR cycle: api/contact.md
      - Fits: api/fits.md
      - From the rheometer: api/rheometer.md
      - Files: api/io.md
  - Performance: performance.md
  - Testing: testing.md
exclude_docs: |
  results/*.csv
  results/*.md
  results/*.json
  results/**/*.md
  results/**/*.csv
  results/**/*.json
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true
