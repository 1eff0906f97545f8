"""Declarative YAML studies: design space -> cached jobs -> CSV tables and plots.

Modules, one concept each:

* :mod:`~optiporous.study.schema`: the study file and its strict loader (``load_study``);
* :mod:`~optiporous.study.space`: the design grammar (values, linspace, logspace, range;
  product, zip, lhs / sobol samplers);
* :mod:`~optiporous.study.jobs`: resolved job configs, replicate seeds, job ids;
* :mod:`~optiporous.study.store`: the job folders (config.json, log.txt, result.json);
* :mod:`~optiporous.study.executors`: serial, process pool, Dask;
* :mod:`~optiporous.study.tables`: results.csv and summary.csv;
* :mod:`~optiporous.study.provenance`: study.json;
* :mod:`~optiporous.study.plots`: one PNG per design key;
* :mod:`~optiporous.study.runner`: ``run_study`` and ``plan_study`` (``optiporous run|plan``).
"""
