"""studies: the studies of the engine and of the paper, built on :mod:`agents` and ``shake_env``.

- :mod:`studies.ladder`, :mod:`studies.ladder_report`: the fidelity ladder and its report
  (``shake-env fidelity``);
- :mod:`studies.lammps_peer`: one evaluation in dem and in LAMMPS (``shake-env fidelity peer``);
- :mod:`studies.campaign`: the study's simulation set (Gamma x reference bodies x seeds), and
  :mod:`studies.campaign_report`, its report (``python -m studies.campaign_report``);
- :mod:`studies.method_comparison`: the method comparison on held-out beds
  (``python -m studies.method_comparison``), with its settings in
  :mod:`studies.method_comparison_config`, the robust task's PPO learning curve in
  :mod:`studies.task_curve` and docs/tasks.md's generated "Reference scores" in
  :mod:`studies.task_report` (``python -m studies.method_comparison --tasks-report``).

Layers, lowest first: ``dem`` < ``shake_env`` < ``agents`` < ``studies`` < ``shake_cli``; a module
imports its own package or lower ones (``tests/test_layers.py`` holds it).
"""
