site_name: rl_uav
site_description: Trajectory learning for multi-UAV aerial base stations in interference-limited uplink networks (RA-QAGC and its baselines), in PyTorch and TorchRL
repo_name: rl_uav
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting_started.md
  - The benchmark: benchmark.md
  - Your own algorithm: learner_api.md
  - Integrations (TorchRL, BenchMARL, PettingZoo): integrations.md
  - "Performance: threads, locks, progress": performance.md
  - Many runs in one process: batched_runs.md
  - Concepts:
      - concepts/index.md
      - The model: concepts/model.md
      - Condensation (stage 1): concepts/condensation.md
      - The environment: concepts/environment.md
      - Learners: concepts/learners.md
      - "MAPPO and IPPO": learners/mappo.md
      - Planners and yardsticks: concepts/planners.md
      - Comparing runs: concepts/reporting.md
      - Statistics: concepts/statistics.md
      - Cities: concepts/cities.md
  - Reference:
      - Configuration: reference/configuration.md
      - Experiments and results: reference/experiments.md
      - Generated tables: reference/generated.md
  - Findings:
      - findings/index.md
      - The paper comparison: findings/paper_comparison.md
      - Moving users: findings/mobility.md
      - Deep learners: findings/deep_learners.md
      - One policy for any layout: findings/generalist.md
      - "The generalist: options dropped": findings/generalist_dropped_options.md
      - At scale: findings/scale.md
      - Cities the planners do not know: findings/cities.md
