# python -m rl_uav.benchmark +experiment=NAME suite=v2 budget=full|smoke   (or +algo=NAME: a learner on the task's reference graph)
# Runs every task x reported scenario seed x learning seed of one scheme through `python -m rl_uav.train -m`
# (train.resume=auto: finished jobs are skipped), plus the normalisers it needs, and writes a scorecard.
defaults:
  - suite: v2
  - _self_

budget: full          # full: the suite's seeds and budgets | smoke: one seed pair, a small budget ("smoke: not comparable")
scheme: null          # set by +experiment=NAME
learner: null         # set by +algo=NAME
row: null             # instead of a scheme: score the row of runs made elsewhere (in the store, imports or leaderboard),
                      # e.g. row=benchmarl_mappo (experiments/integrations/benchmarl_run.py); its normalisers still run
tasks: []            # only these tasks (default: every task of the suite); the aggregate is then over them
run: true            # false: run nothing, score the runs already there (store, leaderboard, imports)
references: false     # true: also run every reference line (oracle, trackers, static_best_hold) on every task
store: benchmark_runs # run dirs: <store>/<task hash>/<scheme>/s<scenario seed>_l<seed>
out: null             # the scorecard's folder; null: <store>/scorecards/<suite>-<budget>/<scheme>
leaderboard: experiments/leaderboard   # committed leaderboards: their runs are reused (same task hash) and compared with
publish: false        # true: merge this suite's runs into <leaderboard>/<suite>/runs.jsonl.gz and regenerate it
imports: []           # folders of finished runs (e.g. a multirun of the same settings) imported by task hash
launcher: []          # extra overrides of every train -m, e.g. [hydra/launcher=local, hydra.launcher.n_jobs=1]
workers: 1            # processes running the tasks' sweeps side by side (a task's sweeps stay in one); 2 on 2 cores
progress: true        # a progress bar over the jobs

hydra:
  run:
    dir: ${store}/.hydra/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
