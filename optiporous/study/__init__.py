"""Declarative YAML studies: design space -> cached jobs -> CSV tables and plots.

Modules, one concept each:

* :mod:`~optiporous.study.schema`: the study file and its strict loader (``load_study``);
* :mod:`~optiporous.study.space`: the design grammar (product, zip), with
  :mod:`~optiporous.study.axes` (one axis: values, linspace, logspace, range) and
  :mod:`~optiporous.study.samplers` (lhs / sobol samples);
* :mod:`~optiporous.study.jobs` (and its fast path ``_fastjobs``): resolved job configs,
  replicate seeds, job ids;
* :mod:`~optiporous.study.worker`: one job run and stored (the one record shape);
* :mod:`~optiporous.study.store`, :mod:`~optiporous.study.fingerprint`,
  :mod:`~optiporous.study.lock`: the job folders, the code that made them, one run per folder;
* :mod:`~optiporous.study.executors`: serial, process pool, Dask;
* :mod:`~optiporous.study.tables`, :mod:`~optiporous.study.progress`,
  :mod:`~optiporous.study.provenance`, :mod:`~optiporous.study.plots`: results.csv and
  summary.csv, progress lines, study.json, one PNG per design key;
* :mod:`~optiporous.study.runner` and :mod:`~optiporous.study.plan`: ``optiporous run|plan``.
"""
