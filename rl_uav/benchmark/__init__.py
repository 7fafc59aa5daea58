"""The rl_uav benchmark: a versioned task suite (``conf/suite/``), a normalised score per run
(0: random legal moves, 1: static_best, on the task's reference graph), scorecards and a
committed leaderboard (``experiments/leaderboard/``). Entry points:
``python -m rl_uav.benchmark`` (score one scheme) and ``python -m rl_uav.benchmark.leaderboard``
(regenerate the leaderboard from its committed runs)."""
