# The benchmark suite, version 1: each task fixes the scenario preset, channel and slots
# (overrides: Hydra overrides applied to conf/train.yaml) and names the graph its
# normaliser planners use (reference_graph: a conf/graph/ name).
# (A minimal version: the benchmark's own file adds its fields beside these two.)
tasks:
  paper:
    overrides: ["scenario=paper"]
    reference_graph: ra_qagc
  paper_mobile:
    overrides: ["scenario=paper_mobile"]
    reference_graph: ra_qagc
  migration:
    overrides: ["scenario=migration"]
    reference_graph: ra_qagc
  walk:
    overrides: ["scenario=walk"]
    reference_graph: ra_qagc
  vehicle:
    overrides: ["scenario=vehicle"]
    reference_graph: ra_qagc
  trace:
    overrides: ["scenario=trace", "scenario.users_csv=examples/trace.csv"]
    reference_graph: ra_qagc
  scale10:
    overrides: ["+preset=scale"]
    reference_graph: ra_qagc
