site_name: jaxgrow
site_description: Differentiable finite-element mechanics in JAX for growing soft tissue
docs_dir: docs
site_dir: site
strict: true
theme:
  name: readthedocs
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
  - mkdocs-jupyter:
      execute: false
      include_source: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Model and validation: guide/model.md
      - Python API: guide/python.md
      - Command line: guide/cli.md
      - Refusals: refusals.md
      - Self-contact and events: guide/self-contact.md
      - Continuation and stability: guide/stability.md
      - Layered tubes and elastic confinement: guide/layers.md
      - Sweeps and phase diagrams: guide/sweeps.md
      - Inverse estimation: guide/inverse.md
      - Solvers and performance: guide/solvers.md
      - Reproducing the paper: guide/paper.md
      - Tests and CI: guide/testing.md
      - Package layout: guide/layout.md
  - API reference:
      - api/index.md
      - api/jaxgrow.md
      - api/solvers.md
      - api/drivers.md
      - api/tube.md
      - api/cli.md
      - api/theory.md
      - api/mesh.md
      - api/layers.md
      - api/confinement.md
      - api/resolution.md
      - api/equilibrium.md
      - api/growth_fields.md
      - api/inverse.md
      - api/contours.md
      - api/sweep.md
      - api/ensemble.md
      - api/parameter_phase.md
      - api/folds.md
      - api/energy_phase.md
      - api/detach_search.md
      - api/stability.md
      - api/wrinkling.md
      - api/onset.md
      - api/onset_sequence.md
      - api/convergence.md
      - api/elastica.md
      - api/check.md
      - api/linear.md
      - api/continuation.md
  - Notebooks:
      - notebooks/quickstart.ipynb
      - notebooks/bifurcation.ipynb
      - notebooks/inverse_growth.ipynb
      - notebooks/phase_diagram.ipynb
      - notebooks/layered_tubes.ipynb
  - Development notes:
      - notes/index.md
      - notes/self-contact.md
      - notes/onset.md
