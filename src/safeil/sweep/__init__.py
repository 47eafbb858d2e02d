"""Campaigns: the paper's experiment grids as one resumable command (``safeil sweep``), run on Ray.

- :mod:`~safeil.sweep.campaign` reads a campaign TOML file and expands its grids into jobs;
- :mod:`~safeil.sweep.commands` lists the safeil commands a job may run and what each produces;
- :mod:`~safeil.sweep.jobs` tells a job's state on disk and builds its command line;
- :mod:`~safeil.sweep.plan` lists what is done, running, partial and to do;
- :mod:`~safeil.sweep.durations` estimates durations for ``--budget``;
- :mod:`~safeil.sweep.worker` runs one job in a subprocess; :mod:`~safeil.sweep.records` writes its record;
- :mod:`~safeil.sweep.runner` runs the jobs on Ray; :mod:`~safeil.sweep.progress` shows them.

Ray is an optional dependency (``pip install "safeil[sweep]"``); the rest of safeil does not import it.
"""
