"""Offline studies of reward learning with simulated teachers: ``rankrl study label-efficiency``.

One module per job, in the order a study uses them:

* ``grid``: the axes (tasks x inputs x methods x K x teachers x budgets x seeds) and their validation;
* ``settings``: pool, fit, evaluation and prices, which a study directory is bound to;
* ``pool``: each task's frames with progress and state, split by episode, cached on disk;
* ``labels``: queries answered by the simulated teacher, stored budget by budget;
* ``runner``: one series of fits of the project's RewardModel, scored by ``metrics``;
* ``results`` and ``execute``: resumable results.csv, worker processes, the progress bar (``progress``);
* ``analysis``, ``report`` and ``figures``: intervals over seeds, report.md with the answers, PNGs;
* ``cli``: the command.
"""
