site_name: fracdamp_env
site_description: Control of a mass-spring-damper whose damper has a state-dependent fractional order
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - The environment: environment.md
  - Tasks:
      - Why each task: tasks.md
      - FracVarOrderOscillator-v0: gallery/FracVarOrderOscillator-v0.md
      - FracVarOrderHarmonic-v0: gallery/FracVarOrderHarmonic-v0.md
      - FracVarOrderImpulse-v0: gallery/FracVarOrderImpulse-v0.md
      - FracVarOrderPrecision-v0: gallery/FracVarOrderPrecision-v0.md
      - FracVarOrderMemory-v0: gallery/FracVarOrderMemory-v0.md
      - FracVarOrderSeismic-v1: gallery/FracVarOrderSeismic-v1.md
  - Numerics: numerics.md
  - Gradients and identification: gradients.md
  - Vector env and RL libraries: vector-env.md
  - Controllers: controllers.md
  - Benchmark: benchmark/README.md
  - Training runs: runs.md
  - Offline datasets: datasets.md
  - Tuning: tuning.md
  - Searches: search/README.md
  - Performance: performance.md
  - The paper: paper.md
  - API reference:
      - fracdamp_env: api/fracdamp_env.md
      - Environments: api/envs.md
      - Solver: api/solver.md
      - Gradients: api/gradients.md
      - Controllers: api/agents.md
      - Training: api/training.md
