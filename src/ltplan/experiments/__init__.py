"""The paper's experiments.

- :mod:`.design`: which runs, horizons and criteria (constants only);
- :mod:`.sine_steer`, :mod:`.validation`: experiment 1 (the sine steer, and the whole procedure
  with goals, files and summary that ``ltplan validate`` and ``ltplan paper`` both run);
- :mod:`.paper`: experiments 2-4 and the orchestration of all five (:func:`.paper.run_paper`);
- :mod:`.closed_loop`: experiment 5 and its verdict;
- :mod:`.timing`: solve times, the paper-style baseline and the interleaved repeats of finding 5;
- :mod:`.findings`, :mod:`.verdicts`: the findings measured from the runs and judged;
- :mod:`.results`: the result types.

Adding an experiment: a module here, its runs in :func:`.paper.run_paper`, its results in
:class:`.results.PaperResults`, its section in :mod:`ltplan.report.content`.
"""
