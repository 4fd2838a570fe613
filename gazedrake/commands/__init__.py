"""The project's two main command lines as importable modules: ``simulate``
(one trial) and ``study`` (a study of many trials). ``scripts/simulate.py``
and ``scripts/run_experiment.py`` run them under their file names, and the
console command ``gazedrake`` (``gazedrake.cli``) under ``gazedrake
simulate`` and ``gazedrake study``: one parser each, the same arguments and
exit codes under every name."""
