"""The tqdm progress bar of a training run.

It shows episodes against the episode budget, or minutes against the wall-clock budget when the run has no
episode budget, and a postfix with the update, episodes, last evaluation and throughput. tqdm is imported when
a bar is made, so the loop imports nothing heavy when it shows no bar.
"""

from __future__ import annotations


class ProgressBar:
    """The tqdm bar: episodes against the episode budget (never past it), or minutes against the time budget.

    A run stops at an update boundary, so it usually ends a few episodes past its budget; the bar stops at
    the budget and the true count is in ``summary.json``. The postfix shows the update, the last evaluation's
    success rate (``-`` before the first) and the samples per second as a whole number (``progress_postfix``).

    Args:
        cfg: the run config (``episodes``, ``minutes``: the budget the bar counts towards).
        desc: the bar's label (method and env).
        state: the loop counters to start from (a resumed run starts where its checkpoint left off).
    """

    def __init__(self, cfg, desc: str, state: dict) -> None:
        from tqdm import tqdm

        self.cfg = cfg
        if cfg.episodes is not None:
            self.bar = tqdm(total=cfg.episodes, initial=min(state["episodes"], cfg.episodes), unit="ep", desc=desc,
                            dynamic_ncols=True)
        else:
            total = round(cfg.minutes, 2)
            self.bar = tqdm(total=total, initial=min(round(state["wall_seconds"] / 60, 2), total), unit="min",
                            desc=desc, dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} min{postfix}")
        self.update(state, None)

    def update(self, state: dict, fps: float | None) -> None:
        """Show the loop counters ``state`` after an update made at ``fps`` samples per second."""
        if self.cfg.episodes is not None:
            self.bar.n = min(state["episodes"], self.cfg.episodes)
        else:
            self.bar.n = min(round(state["wall_seconds"] / 60, 2), self.bar.total)
        self.bar.set_postfix_str(progress_postfix(state, fps), refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


def progress_postfix(state: dict, fps: float | None) -> str:
    """The bar's postfix, e.g. ``upd=12, ep=340, eval=0.85, fps=2048`` (``-`` for what is not known yet)."""
    last_eval = state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else None
    return (f"upd={state['update']}, ep={state['episodes']}, "
            f"eval={'-' if last_eval is None else f'{last_eval:.2f}'}, "
            f"fps={'-' if fps is None else f'{fps:.0f}'}")
