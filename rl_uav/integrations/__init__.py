"""rl_uav from other libraries' side: one factory for the env (:func:`make_env`), the suite's
tasks, and views for PettingZoo (``rl_uav.integrations.pettingzoo``) and BenchMARL
(``rl_uav.integrations.benchmarl``), each imported only when asked for."""

from rl_uav.integrations.factory import make_env, suite_tasks

__all__ = ["make_env", "suite_tasks"]
