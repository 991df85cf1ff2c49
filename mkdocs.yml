site_name: flapopt
site_description: Optimal control and design optimisation of flapping wings in CasADi
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - How-to:
      - Batch runs and Dask clusters: batch.md
      - Rotation-stage controller report: stage.md
      - Steering and minimum-time transitions: steering.md
      - Free-body yaw turn: free_turn.md
      - Passive pitch and actuator coupling: passive_pitch.md
      - Free flight (body + two wings): free_flight.md
      - "Hover control: derivatives, stabiliser, closed loop": hover_control.md
      - Wing modes from plate FE or ABAQUS: fem.md
      - "Bring your own wing: definitions, modes, design map": wings.md
      - Reproducing the dissertation: reproduction.md
  - Theory:
      - The model core (equation ↔ code): model.md
      - Optimal-control problems (flapopt.ocp): transcription.md
      - Gallery of problems: gallery.md
      - What success means: success.md
      - Performance: performance.md
      - Conventions and seed slips: conventions.md
      - Validation against the seed: validation.md
  - Developer guide: developer.md
  - API reference:
      - kinematics: api/kinematics.md
      - wing: api/wing.md
      - presets: api/presets.md
      - aero: api/aero.md
      - structure: api/structure.md
      - power: api/power.md
      - model: api/model.md
      - simulate: api/simulate.md
      - wingbeat: api/wingbeat.md
      - ocp: api/ocp.md
      - hover: api/hover.md
      - fem: api/fem.md
      - wings as built: api/wings.md
      - wing co-design: api/wing_design.md
      - steering: api/steering.md
      - free flight: api/free_flight.md
      - studies: api/studies.md
      - batch: api/batch.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            heading_level: 2
            show_root_heading: true
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
markdown_extensions:
  - tables
  - toc:
      permalink: true
