"""taskgrasp's Hydra launchers (``hydra/launcher=joblib|ray|slurm|slurm_local``).

Hydra instantiates launchers only from modules of the ``hydra_plugins`` namespace package,
hence this package beside ``taskgrasp_core``; the code is in :mod:`.launchers`.
"""
