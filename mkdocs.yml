site_name: bearingjax
site_description: Differentiable vibration of a rigid rotor on wavy ball bearings, in JAX (Jang & Jeong 2004).
docs_dir: docs
watch: [bearingjax, README.md]  # mkdocs serve reloads on docstring edits too
strict: true  # warnings are errors (CI runs `mkdocs build --strict` as well)

theme:
  name: material
  features:
    - navigation.sections
    - toc.integrate
    - content.code.copy
  palette:
    - scheme: default
      primary: white
      accent: amber
      toggle:
        icon: material/weather-night
        name: Switch to dark mode
    - scheme: slate
      primary: black
      accent: amber
      toggle:
        icon: material/weather-sunny
        name: Switch to light mode
  icon:
    logo: material/sine-wave

markdown_extensions:
  - admonition
  - tables
  - attr_list
  - md_in_html
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:  # --8<-- "examples/..." includes a file of the repository
      base_path: [.]
      check_paths: true
  - pymdownx.arithmatex:  # LaTeX between \( \) and $$ $$, rendered by MathJax
      generic: true
  - toc:
      permalink: "¤"
      toc_depth: 3

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - autorefs
  - mkdocs-jupyter:
      execute: false  # the notebooks are committed executed; the slow tests re-run them
      include: ["*.ipynb"]
      include_source: true
      ignore_h1_titles: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null  # Markdown as written: **Arguments:** bullets, [`x`][] links
            show_root_heading: true
            show_root_full_path: true
            show_root_members_full_path: false
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_if_no_docstring: false  # dataclass fields are in the class docstring
            show_labels: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            show_source: false
            show_bases: false
            members_order: source
            inherited_members: false
            filters: ["!^_", "^__init__$"]
            merge_init_into_class: true
            heading_level: 3

nav:
  - Home: index.md
  - Capabilities:
      - The physics and its equations:
          - physics/index.md
          - Geometry and Hertz contact: physics/geometry-hertz.md
          - One ball's equilibrium: physics/ball-equilibrium.md
          - The rotor: physics/rotor.md
          - Waviness: physics/waviness.md
          - Frequency families: physics/frequencies.md
      - Operating point: operating-point.md
      - Simulation and spectra: simulation.md
      - Frequency-domain paths and the spectral engine: frequency-domain.md
      - Identification: identification.md
      - Monte Carlo: monte-carlo.md
      - Command line and study files: cli.md
      - ROSS export: ross.md
      - Result codes and errors: results.md
      - Units, precision and compilation: units.md
  - Notebooks:
      - Operating point: notebooks/01_operating_point.ipynb
      - Two-bearing interaction: notebooks/02_two_bearing_interaction.ipynb
      - Identification: notebooks/03_identification.ipynb
      - Monte Carlo: notebooks/04_monte_carlo.ipynb
      - Spectral engine: notebooks/05_spectral_engine.ipynb
      - ISO 15242 rig: notebooks/06_iso15242_rig.ipynb
  - API reference:
      - bearingjax: api/bearingjax.md
      - bearingjax.internal: api/internal.md
  - "Contributing: what is where": contributing.md
