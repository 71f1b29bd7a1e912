"""An evaluation during training: the method's deterministic evaluation, its history and the best-checkpoint rule.

The method evaluates its deterministic policy on fixed evaluation seeds (``Job.evaluate``), so evaluations of
one run compare like with like. Each one joins the run's evaluation history (``state["eval_history"]``, kept
in every checkpoint); one whose success rate beats every earlier one is the run's best, and the loop then
writes the ``best`` checkpoint (the first evaluation always is: the history starts at ``best_success=-1``).
"""

from __future__ import annotations

from collections.abc import Callable


def evaluate_update(evaluate: Callable[[], dict[str, float]], state: dict) -> tuple[dict[str, float], bool]:
    """Evaluate the policy after the update ``state`` holds, and add the result to ``state``'s history.

    Args:
        evaluate: the method's evaluation (``eval/success_rate``, ``eval/return``, ``eval/ep_length``).
        state: the loop counters; ``eval_history`` gains an entry and ``best_success`` rises to a new best.

    Returns:
        The evaluation's figures, and whether it is the best so far (the caller writes the best checkpoint).
    """
    result = evaluate()
    state["eval_history"].append({"update": state["update"], "episodes": state["episodes"],
                                  "env_steps": state["env_steps"], **result})
    best = result["eval/success_rate"] > state["best_success"]  # a tie keeps the earlier checkpoint
    if best:
        state["best_success"] = result["eval/success_rate"]
    return result, best
